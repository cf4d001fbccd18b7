//! TLS and user/password authentication between nodes, as the README's fleet deployment has
//! it: a tracker listens on `tls/127.0.0.1:PORT` with a certificate signed by a CA made for this
//! test and a user/password dictionary; a LiDAR replay that trusts that CA and knows a password
//! gets every track frame in lock-step, and so does the test's own session reading the status.
//! A LiDAR that trusts another CA, or gives a wrong password, cannot connect: it gives up, and
//! the tracker receives nothing from it.

mod common;

use common::net::*;
use eagermot::net::{Keys, ZenohArgs, monitor::query_status};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A CA and a certificate it signs for 127.0.0.1: (CA file, certificate file, key file).
fn make_ca(dir: &Path, name: &str) -> (PathBuf, PathBuf, PathBuf) {
    use rcgen::{BasicConstraints, CertificateParams, CertifiedIssuer, DnType, IsCa, KeyPair};
    let mut ca = CertificateParams::new(Vec::<String>::new()).unwrap();
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.distinguished_name
        .push(DnType::CommonName, format!("eagermot test CA {name}"));
    let ca = CertifiedIssuer::self_signed(ca, KeyPair::generate().unwrap()).unwrap();
    let key = KeyPair::generate().unwrap();
    let cert = CertificateParams::new(vec!["127.0.0.1".to_string(), "localhost".to_string()])
        .unwrap()
        .signed_by(&key, &ca)
        .unwrap();
    let files = (
        dir.join(format!("{name}-ca.pem")),
        dir.join(format!("{name}-cert.pem")),
        dir.join(format!("{name}-key.pem")),
    );
    std::fs::write(&files.0, ca.pem()).unwrap();
    std::fs::write(&files.1, cert.pem()).unwrap();
    std::fs::write(&files.2, key.serialize_pem()).unwrap();
    files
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
        let mut a = strings(&[
            "--no-multicast-scouting",
            "--site",
            site,
            "--connect",
            &ep,
            "--data",
            data.to_str().unwrap(),
            "--seq",
            "0014",
            "--lockstep",
            "--timeout-s",
            timeout,
        ]);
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
        rt.block_on(async {
            let s = ztimeout!(args.open()).expect("session");
            let st = ztimeout!(query_status(
                &s,
                &Keys::new("eagermot", site),
                Duration::from_secs(3)
            ))
            .unwrap_or_default();
            ztimeout!(s.close()).ok();
            st
        })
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
