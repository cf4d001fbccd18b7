//! TLS and user/password authentication between nodes, as the README's fleet deployment has
//! it: a tracker listens on `tls/127.0.0.1:PORT` with a certificate signed by a CA made for this
//! test and a user/password dictionary; a LiDAR replay that trusts that CA and knows a password
//! gets every track frame in lock-step, and so does the test's own session reading the status.
//! A LiDAR that trusts another CA, or gives a wrong password, cannot connect: it gives up, and
//! the tracker receives nothing from it. With mutual TLS the tracker also asks for the
//! connecting node's certificate: one signed by the site's CA gets through, none or one from
//! another CA is refused.

mod common;

use common::net::*;
use eagermot::net::ZenohArgs;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A CA made for a test, with its certificate written to `<name>-ca.pem`.
struct TestCa {
    issuer: rcgen::CertifiedIssuer<'static, rcgen::KeyPair>,
    file: PathBuf,
    dir: PathBuf,
}

impl TestCa {
    fn new(dir: &Path, name: &str) -> Self {
        use rcgen::{BasicConstraints, CertificateParams, CertifiedIssuer, DnType, IsCa, KeyPair};
        let mut ca = CertificateParams::new(Vec::<String>::new()).unwrap();
        ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        ca.distinguished_name
            .push(DnType::CommonName, format!("eagermot test CA {name}"));
        let issuer = CertifiedIssuer::self_signed(ca, KeyPair::generate().unwrap()).unwrap();
        let file = dir.join(format!("{name}-ca.pem"));
        std::fs::write(&file, issuer.pem()).unwrap();
        Self {
            issuer,
            file,
            dir: dir.to_path_buf(),
        }
    }

    /// A certificate for 127.0.0.1 signed by this CA: (certificate file, key file), named
    /// `<name>-cert.pem`, `<name>-key.pem`.
    fn issue(&self, name: &str) -> (PathBuf, PathBuf) {
        use rcgen::{CertificateParams, KeyPair};
        let key = KeyPair::generate().unwrap();
        let cert = CertificateParams::new(vec!["127.0.0.1".to_string(), "localhost".to_string()])
            .unwrap()
            .signed_by(&key, &self.issuer)
            .unwrap();
        let files = (
            self.dir.join(format!("{name}-cert.pem")),
            self.dir.join(format!("{name}-key.pem")),
        );
        std::fs::write(&files.0, cert.pem()).unwrap();
        std::fs::write(&files.1, key.serialize_pem()).unwrap();
        files
    }
}

/// A CA and a certificate it signs for 127.0.0.1: (CA file, certificate file, key file).
fn make_ca(dir: &Path, name: &str) -> (PathBuf, PathBuf, PathBuf) {
    let ca = TestCa::new(dir, name);
    let (cert, key) = ca.issue(name);
    (ca.file, cert, key)
}

/// `--cfg KEY:"VALUE"` (a JSON5 string).
fn cfg(key: &str, value: &str) -> [String; 2] {
    ["--cfg".to_string(), format!("{key}:{value:?}")]
}

/// `--cfg transport/link/tls/KEY:"PATH"`.
fn tls_cfg(key: &str, path: &Path) -> [String; 2] {
    cfg(&format!("transport/link/tls/{key}"), path.to_str().unwrap())
}

/// The user and password a connecting node presents (`KEY:VALUE` settings).
fn login(password: &str) -> Vec<String> {
    vec![
        "transport/auth/usrpwd/user:\"lidar\"".to_string(),
        format!("transport/auth/usrpwd/password:{password:?}"),
    ]
}

#[test]
fn nodes_talk_over_tls_with_passwords_and_strangers_are_refused() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("net-tls");
    let (ca, cert, key) = make_ca(&out, "site");
    let (other_ca, _, _) = make_ca(&out, "other");
    let port = free_port();
    let ep = format!("tls/127.0.0.1:{port}");
    let site = "tls";

    let mut t = strings(&[
        "--no-multicast-scouting",
        "--site",
        site,
        "--listen",
        &ep,
        "--first-track-id",
        "1",
        "--run-for-s",
        "120",
        "--deadline-ms",
        "10000",
    ]);
    t.extend(tls_cfg("listen_private_key", &key));
    t.extend(tls_cfg("listen_certificate", &cert));
    let users = out.join("users.txt");
    std::fs::write(&users, "lidar:s3cret\nmonitor:other\n").unwrap();
    t.extend(cfg(
        "transport/auth/usrpwd/dictionary_file",
        users.to_str().unwrap(),
    ));
    let _tracker = Proc::spawn(TRACKER, &t, &out.join("tracker.log"));
    wait_listening(port);

    let lidar = |ca: &Path, password: &str, timeout: &str| {
        let mut a = strings(&["--no-multicast-scouting", "--site", site, "--connect", &ep]);
        a.extend(lockstep_replay(&data, "0014", timeout));
        a.extend(tls_cfg("root_ca_certificate", ca));
        for kv in login(password) {
            a.extend(["--cfg".to_string(), kv]);
        }
        a
    };
    let (rc, _) = Proc::spawn(LIDAR, &lidar(&ca, "s3cret", "30"), &out.join("lidar.log"))
        .wait(Duration::from_secs(60));
    assert_eq!(rc, 0, "LiDAR over TLS, see {}", out.display());

    let rt = runtime();
    let status_as = |ca: &Path, password: &str| {
        let mut args = ZenohArgs::loopback(site, vec![], vec![ep.clone()]);
        args.cfg = vec![format!(
            "transport/link/tls/root_ca_certificate:{:?}",
            ca.to_str().unwrap()
        )];
        args.cfg.extend(login(password));
        site_status(&rt, &args, site)
    };
    let st = status_as(&ca, "s3cret");
    assert_eq!(st.len(), 1, "status over TLS");
    assert_eq!(
        (st[0].steps, st[0].lidar_batches),
        (106, 106),
        "{:?}",
        st[0]
    );

    // Another CA (the TLS handshake fails), or the right CA and a wrong password
    // (authentication fails): the replay gives up waiting for the tracker.
    for (ca, password, log, who) in [
        (
            &other_ca,
            "s3cret",
            "lidar-untrusted.log",
            "trusting another CA",
        ),
        (&ca, "guess", "lidar-password.log", "with a wrong password"),
    ] {
        let (rc, _) = Proc::spawn(LIDAR, &lidar(ca, password, "3"), &out.join(log))
            .wait(Duration::from_secs(30));
        assert_ne!(rc, 0, "a LiDAR {who} must not get through");
    }
    assert!(
        status_as(&ca, "guess").is_empty(),
        "no status with a wrong password"
    );
    assert!(
        status_as(&other_ca, "s3cret").is_empty(),
        "no status for an untrusted client"
    );
    let st = status_as(&ca, "s3cret");
    assert_eq!(st.len(), 1);
    assert_eq!(
        st[0].lidar_batches, 106,
        "nothing more arrived: {:?}",
        st[0]
    );
}

/// The setting that turns on mutual TLS (the listener asks for, the connecting side presents,
/// a certificate).
const MTLS: &str = "transport/link/tls/enable_mtls:true";

/// Mutual TLS: the tracker verifies the connecting node's certificate against the site's CA
/// (`enable_mtls`); a LiDAR with a certificate from that CA runs in lock-step, one with no
/// certificate or with another CA's is refused and nothing of it arrives.
#[test]
fn mutual_tls_admits_only_nodes_with_a_certificate_of_the_sites_ca() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("net-mtls");
    let site_ca = TestCa::new(&out, "site");
    let ca = site_ca.file.clone();
    let (cert, key) = site_ca.issue("tracker");
    let (lidar_cert, lidar_key) = site_ca.issue("lidar");
    let (_, other_cert, other_key) = make_ca(&out, "other");
    let port = free_port();
    let ep = format!("tls/127.0.0.1:{port}");
    let site = "mtls";
    let mut t = strings(&[
        "--no-multicast-scouting",
        "--site",
        site,
        "--listen",
        &ep,
        "--run-for-s",
        "120",
        "--deadline-ms",
        "10000",
    ]);
    t.extend(tls_cfg("listen_private_key", &key));
    t.extend(tls_cfg("listen_certificate", &cert));
    t.extend(tls_cfg("root_ca_certificate", &ca));
    t.extend(["--cfg".to_string(), MTLS.to_string()]);
    let _tracker = Proc::spawn(TRACKER, &t, &out.join("tracker.log"));
    wait_listening(port);

    let lidar = |identity: Option<(&Path, &Path)>, timeout: &str| {
        let mut a = strings(&["--no-multicast-scouting", "--site", site, "--connect", &ep]);
        a.extend(lockstep_replay(&data, "0014", timeout));
        a.extend(tls_cfg("root_ca_certificate", &ca));
        if let Some((c, k)) = identity {
            // A connecting node presents its certificate only with mTLS on its side too.
            a.extend(["--cfg".to_string(), MTLS.to_string()]);
            a.extend(tls_cfg("connect_certificate", c));
            a.extend(tls_cfg("connect_private_key", k));
        }
        a
    };
    for (identity, log, who) in [
        (None, "lidar-anonymous.log", "without a certificate"),
        (
            Some((other_cert.as_path(), other_key.as_path())),
            "lidar-other.log",
            "with another CA's certificate",
        ),
    ] {
        let (rc, _) =
            Proc::spawn(LIDAR, &lidar(identity, "3"), &out.join(log)).wait(Duration::from_secs(30));
        assert_ne!(
            rc,
            0,
            "a LiDAR {who} must be refused, see {}",
            out.display()
        );
    }
    let (rc, _) = Proc::spawn(
        LIDAR,
        &lidar(Some((&lidar_cert, &lidar_key)), "30"),
        &out.join("lidar.log"),
    )
    .wait(Duration::from_secs(60));
    assert_eq!(
        rc,
        0,
        "LiDAR with the site's certificate, see {}",
        out.display()
    );

    // The status, read with the LiDAR's identity: every sweep of the admitted LiDAR and
    // nothing of the refused ones.
    let mut args = ZenohArgs::loopback(site, vec![], vec![ep.clone()]);
    args.cfg.push(MTLS.to_string());
    for (k, p) in [
        ("root_ca_certificate", &ca),
        ("connect_certificate", &lidar_cert),
        ("connect_private_key", &lidar_key),
    ] {
        args.cfg
            .push(format!("transport/link/tls/{k}:{:?}", p.to_str().unwrap()));
    }
    let st = site_status(&runtime(), &args, site);
    assert_eq!(st.len(), 1, "status over mutual TLS");
    assert_eq!(
        (st[0].steps, st[0].lidar_batches),
        (106, 106),
        "{:?}",
        st[0]
    );
}
