//! Zenoh's usual command-line flags, shared by every node (flattened into each binary's
//! arguments), and the session they open.

use crate::error::{Error, Result};
use std::path::PathBuf;

/// `--mode`, `--connect`, `--listen`, `--config`, `--no-multicast-scouting`, `--cfg KEY:VALUE`,
/// `--prefix`, `--site`.
#[derive(Debug, Clone, clap::Args)]
pub struct ZenohArgs {
    /// Zenoh mode: peer, client or router (default: the `--config` file's, else peer).
    #[arg(long, value_parser = ["peer", "client", "router"])]
    pub mode: Option<String>,
    /// Endpoints to connect to, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(short = 'e', long)]
    pub connect: Vec<String>,
    /// Endpoints to listen on, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(short = 'l', long)]
    pub listen: Vec<String>,
    /// A Zenoh configuration file (JSON5); the flags above override it.
    #[arg(short = 'c', long)]
    pub config: Option<PathBuf>,
    /// Disable multicast scouting (use explicit endpoints only).
    #[arg(long)]
    pub no_multicast_scouting: bool,
    /// Any Zenoh configuration value, `KEY:VALUE` with VALUE in JSON5 (repeatable).
    #[arg(long = "cfg")]
    pub cfg: Vec<String>,
    /// Key expression prefix.
    #[arg(long, default_value = "eagermot")]
    pub prefix: String,
    /// Site name (a vehicle, a roadside unit); `*` for every site where it makes sense.
    #[arg(long, default_value = "site")]
    pub site: String,
}

impl Default for ZenohArgs {
    fn default() -> Self {
        Self {
            mode: None,
            connect: Vec::new(),
            listen: Vec::new(),
            config: None,
            no_multicast_scouting: false,
            cfg: Vec::new(),
            prefix: "eagermot".into(),
            site: "site".into(),
        }
    }
}

/// A TCP port on 127.0.0.1 free now (bound, then released), for a node to listen on.
pub fn free_loopback_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(Error::Socket)?;
    Ok(l.local_addr().map_err(Error::Socket)?.port())
}

impl ZenohArgs {
    /// Peers on loopback: listen on / connect to the given endpoints, no multicast scouting.
    pub fn loopback(site: &str, listen: Vec<String>, connect: Vec<String>) -> Self {
        Self {
            listen,
            connect,
            no_multicast_scouting: true,
            site: site.into(),
            ..Self::default()
        }
    }

    /// The Zenoh configuration these flags describe.
    pub fn zenoh_config(&self) -> Result<zenoh::Config> {
        let mut c = match &self.config {
            Some(p) => zenoh::Config::from_file(p)
                .map_err(|e| Error::Config(format!("{}: {e}", p.display())))?,
            None => zenoh::Config::default(),
        };
        let set = |c: &mut zenoh::Config, k: &str, v: String| {
            c.insert_json5(k, &v)
                .map_err(|e| Error::Config(format!("zenoh config {k}={v}: {e}")))
        };
        // A flag overrides the file only when it is given.
        if let Some(mode) = &self.mode {
            set(&mut c, "mode", format!("{mode:?}"))?;
        }
        if !self.connect.is_empty() {
            set(
                &mut c,
                "connect/endpoints",
                serde_json::to_string(&self.connect)?,
            )?;
        }
        if !self.listen.is_empty() {
            set(
                &mut c,
                "listen/endpoints",
                serde_json::to_string(&self.listen)?,
            )?;
        }
        if self.no_multicast_scouting {
            set(&mut c, "scouting/multicast/enabled", "false".into())?;
        }
        for kv in &self.cfg {
            let (k, v) = kv
                .split_once(':')
                .ok_or_else(|| Error::Usage(format!("--cfg expects KEY:VALUE, got {kv:?}")))?;
            set(&mut c, k, v.to_string())?;
        }
        Ok(c)
    }

    /// Opens the session.
    pub async fn open(&self) -> Result<zenoh::Session> {
        let c = self.zenoh_config()?;
        zenoh::open(c)
            .await
            .map_err(|e| Error::zenoh(format!("opening the session: {e}")))
    }

    /// Whether these flags turn on Zenoh's low-latency transport, under which a subscriber that
    /// stops reading blocks the publisher instead of losing frames (docs/wire.md §3.4).
    pub fn lowlatency(&self) -> Result<bool> {
        let c = self.zenoh_config()?;
        Ok(c.get_json("transport/unicast/lowlatency")
            .is_ok_and(|v| v == "true"))
    }

    pub fn keys(&self) -> super::keys::Keys {
        super::keys::Keys::new(self.prefix.clone(), self.site.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        zenoh: ZenohArgs,
    }

    fn mode_of(args: &[&str]) -> String {
        let cli = Cli::try_parse_from(std::iter::once("node").chain(args.iter().copied())).unwrap();
        cli.zenoh.zenoh_config().unwrap().get_json("mode").unwrap()
    }

    #[test]
    fn the_mode_flag_overrides_the_file_only_when_given() {
        let dir = std::env::temp_dir().join(format!("eagermot-args-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("client.json5");
        std::fs::write(&file, "{ mode: \"client\" }").unwrap();
        let f = file.to_str().unwrap();
        assert_eq!(mode_of(&["--config", f]), "\"client\"");
        assert_eq!(mode_of(&["--config", f, "--mode", "router"]), "\"router\"");
        assert_eq!(mode_of(&["--mode", "client"]), "\"client\"");
        // Neither: left to Zenoh, whose default is peer.
        assert_eq!(mode_of(&[]), "null");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_low_latency_transport_is_seen() {
        let low = |args: &[&str]| {
            let it = std::iter::once("node").chain(args.iter().copied());
            Cli::try_parse_from(it).unwrap().zenoh.lowlatency().unwrap()
        };
        assert!(!low(&[]));
        assert!(low(&["--cfg", "transport/unicast/lowlatency:true"]));
        assert!(!low(&["--cfg", "transport/unicast/lowlatency:false"]));
    }
}
