//! Access control (config/zenoh/acl-router.json5): a router with the shipped ACL on loopback,
//! every role a client with its own user name and password. The allowed traffic flows (a
//! camera's and a LiDAR's boxes reach their site's tracker, the tracker's frames and status
//! answers reach a monitor, the recorder answers a monitor's history and status queries), and
//! nothing else does: a camera cannot publish 3D boxes, track frames or another site's boxes;
//! a monitor cannot publish anything; a forged track frame never reaches the monitor; a camera
//! cannot read the site's status, nor ask or answer as the recorder.

mod common;

use common::net::*;
use eagermot::net::ZenohArgs;
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

const USERS: [&str; 7] = [
    "north-camera",
    "north-lidar",
    "north-tracker",
    "south-camera",
    "south-tracker",
    "monitor",
    "recorder",
];

/// The password of a user in the test's dictionary.
fn password(user: &str) -> String {
    format!("pw-{user}")
}

/// The router's flags: the shipped file, a loopback endpoint, the test's password file.
fn router_args(port: u16, users: &std::path::Path) -> ZenohArgs {
    let mut a = ZenohArgs::loopback("acl", vec![endpoint(port)], vec![]);
    a.config =
        Some(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/zenoh/acl-router.json5"));
    a.cfg = vec![format!(
        "transport/auth/usrpwd/dictionary_file:{:?}",
        users.to_str().unwrap()
    )];
    a
}

/// The flags of a client `user` (its password) connecting to the router.
fn client_args(user: &str, port: u16) -> ZenohArgs {
    let mut a = ZenohArgs::loopback("acl", vec![], vec![endpoint(port)]);
    a.mode = Some("client".into());
    a.cfg = vec![
        format!("transport/auth/usrpwd/user:{user:?}"),
        format!("transport/auth/usrpwd/password:{:?}", password(user)),
    ];
    a
}

/// A client session of `user` connected to the router.
async fn login(user: &str, port: u16) -> zenoh::Session {
    ztimeout!(client_args(user, port).open()).expect("session")
}

/// What a subscriber received: the payloads as text.
type Inbox = Arc<Mutex<BTreeSet<String>>>;

async fn subscribe(s: &zenoh::Session, key: &str) -> (zenoh::pubsub::Subscriber<()>, Inbox) {
    let inbox: Inbox = Arc::default();
    let i = inbox.clone();
    let sub = ztimeout!(s.declare_subscriber(key).callback(move |sample| {
        let text = String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned();
        i.lock().unwrap().insert(text);
    }))
    .expect("subscriber");
    (sub, inbox)
}

/// A queryable on `key` that answers every query with one reply.
async fn answer(s: &zenoh::Session, key: &'static str) -> zenoh::query::Queryable<()> {
    ztimeout!(s.declare_queryable(key).callback(|q| {
        tokio::spawn(async move {
            let key = q.key_expr().clone();
            q.reply(key, "answer").await.ok();
        });
    }))
    .expect("queryable")
}

/// The number of good replies to a query on `key` (2 s).
async fn ask(s: &zenoh::Session, key: &str) -> usize {
    let replies = ztimeout!(s.get(key).timeout(Duration::from_secs(2))).expect("get");
    let mut n = 0;
    while let Ok(r) = replies.recv_async().await {
        n += usize::from(r.result().is_ok());
    }
    n
}

fn got(i: &Inbox) -> BTreeSet<String> {
    i.lock().unwrap().clone()
}

fn set(v: &[&str]) -> BTreeSet<String> {
    v.iter().map(|s| s.to_string()).collect()
}

#[test]
fn each_role_does_only_what_the_acl_allows() {
    let out = common::temp_dir("net-acl");
    let users = out.join("users.txt");
    let dict: String = USERS
        .iter()
        .map(|u| format!("{u}:{}\n", password(u)))
        .collect();
    std::fs::write(&users, dict).unwrap();
    let port = free_port();
    let rt = runtime();
    rt.block_on(async {
        let router = ztimeout!(router_args(port, &users).open()).expect("router");
        let [cam, lidar, trk, south_cam, south_trk, monitor, recorder] = [
            login(USERS[0], port).await,
            login(USERS[1], port).await,
            login(USERS[2], port).await,
            login(USERS[3], port).await,
            login(USERS[4], port).await,
            login(USERS[5], port).await,
            login(USERS[6], port).await,
        ];
        // The north tracker's inputs, the south tracker's camera input, and what a monitor
        // and a recorder of every site see.
        let (_s1, trk_in) = subscribe(&trk, "eagermot/north/camera/*/boxes2d").await;
        let (_s1b, trk_in3) = subscribe(&trk, "eagermot/north/lidar/*/boxes3d").await;
        let (_s2, south_in) = subscribe(&south_trk, "eagermot/south/camera/**").await;
        let (_s3, mon_in) = subscribe(&monitor, "eagermot/*/tracks").await;
        let (_s4, rec_in) = subscribe(&recorder, "eagermot/*/tracks").await;
        // The north tracker answers status queries, the camera for its calibration.
        let _q1 = answer(&trk, "eagermot/north/status").await;
        let _q2 = answer(&cam, "eagermot/north/camera/cam0/calib").await;
        // The recorder answers for the recorded history and its status; a camera that tries
        // to answer for the recorded history is not heard.
        let _q3 = answer(&recorder, "eagermot/north/recorder/tracks").await;
        let _q4 = answer(&recorder, "eagermot/@recorder/recorder/status").await;
        let _q5 = answer(&cam, "eagermot/south/recorder/tracks").await;
        tokio::time::sleep(Duration::from_millis(500)).await;

        // Denied first: a camera's 3D boxes, a forged track frame, another site's boxes; a
        // monitor publishing anything; a recorder forging tracks.
        let put = |s: &zenoh::Session, k: &'static str, v: &'static str| {
            let s = s.clone();
            async move { ztimeout!(s.put(k, v)).expect("put") }
        };
        put(&cam, "eagermot/north/lidar/velo/boxes3d", "camera-as-lidar").await;
        put(&cam, "eagermot/north/tracks", "forged-by-camera").await;
        put(
            &cam,
            "eagermot/south/camera/cam0/boxes2d",
            "camera-on-south",
        )
        .await;
        put(&lidar, "eagermot/north/tracks", "forged-by-lidar").await;
        put(&monitor, "eagermot/north/tracks", "forged-by-monitor").await;
        put(
            &monitor,
            "eagermot/north/camera/cam0/boxes2d",
            "monitor-as-camera",
        )
        .await;
        put(&recorder, "eagermot/south/tracks", "forged-by-recorder").await;
        put(
            &south_cam,
            "eagermot/north/camera/cam0/boxes2d",
            "south-on-north",
        )
        .await;
        // Then the allowed traffic.
        put(&cam, "eagermot/north/camera/cam0/boxes2d", "boxes2d").await;
        put(&lidar, "eagermot/north/lidar/velo/boxes3d", "boxes3d").await;
        put(&trk, "eagermot/north/tracks", "tracks-north").await;
        put(
            &south_cam,
            "eagermot/south/camera/cam0/boxes2d",
            "boxes2d-south",
        )
        .await;
        put(&south_trk, "eagermot/south/tracks", "tracks-south").await;

        let want_trk = set(&["boxes2d"]);
        let want_trk3 = set(&["boxes3d"]);
        // A session's own puts reach its own subscribers without the router: each of the two
        // sees its own forgery, and neither the other's.
        let want_mon = set(&["tracks-north", "tracks-south", "forged-by-monitor"]);
        let want_rec = set(&["tracks-north", "tracks-south", "forged-by-recorder"]);
        let want_south = set(&["boxes2d-south"]);
        eventually(Duration::from_secs(10), || {
            got(&trk_in) == want_trk
                && got(&trk_in3) == want_trk3
                && got(&mon_in) == want_mon
                && got(&rec_in) == want_rec
                && got(&south_in) == want_south
        })
        .await;
        // Time for anything denied that was still on its way.
        tokio::time::sleep(Duration::from_millis(500)).await;
        assert_eq!(got(&trk_in), want_trk, "the north tracker's 2D input");
        assert_eq!(got(&trk_in3), want_trk3, "the north tracker's 3D input");
        assert_eq!(
            got(&south_in),
            want_south,
            "the south tracker's camera input"
        );
        assert_eq!(got(&mon_in), want_mon, "what the monitor received");
        assert_eq!(got(&rec_in), want_rec, "what the recorder received");

        // Queries: a monitor gets the status, a camera does not; the tracker gets the
        // camera's calibration, a monitor does not.
        let status = "eagermot/north/status";
        let calib = "eagermot/north/camera/cam0/calib";
        assert_eq!(ask(&monitor, status).await, 1, "a monitor reads the status");
        assert_eq!(
            ask(&cam, status).await,
            0,
            "a camera cannot read the status"
        );
        assert_eq!(
            ask(&trk, calib).await,
            1,
            "the tracker reads the calibration"
        );
        assert_eq!(
            ask(&monitor, calib).await,
            0,
            "a monitor cannot ask a camera"
        );
        let recorded = "eagermot/north/recorder/tracks";
        assert_eq!(
            ask(&monitor, recorded).await,
            1,
            "a monitor asks the recorder"
        );
        let rec_status = "eagermot/@recorder/recorder/status";
        assert_eq!(ask(&monitor, rec_status).await, 1, "and its status");
        assert_eq!(
            ask(&monitor, "eagermot/south/recorder/tracks").await,
            0,
            "a camera cannot answer as the recorder"
        );
        assert_eq!(
            ask(&cam, recorded).await,
            0,
            "a camera cannot ask the recorder"
        );

        for s in [
            cam, lidar, trk, south_cam, south_trk, monitor, recorder, router,
        ] {
            ztimeout!(s.close()).ok();
        }
    });
}

/// The real nodes under the shipped ACL: a tracker and a lock-step LiDAR replay of the north
/// site, each logged in as its role through the ACL router, run a KITTI sequence through;
/// a monitor reads the tracker's status with every sweep in it.
#[test]
fn the_nodes_run_under_the_acl() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("net-acl-nodes");
    let users = out.join("users.txt");
    let dict: String = USERS
        .iter()
        .map(|u| format!("{u}:{}\n", password(u)))
        .collect();
    std::fs::write(&users, dict).unwrap();
    let port = free_port();
    let rt = runtime();
    let router = rt
        .block_on(async { ztimeout!(router_args(port, &users).open()) })
        .expect("router");
    let node = |user: &str, extra: &[&str]| {
        let mut a = strings(&[
            "--no-multicast-scouting",
            "--mode",
            "client",
            "--site",
            "north",
            "--connect",
            &endpoint(port),
            "--cfg",
            &format!("transport/auth/usrpwd/user:{user:?}"),
            "--cfg",
            &format!("transport/auth/usrpwd/password:{:?}", password(user)),
        ]);
        a.extend(strings(extra));
        a
    };
    let _tracker = Proc::spawn(
        TRACKER,
        &node(
            "north-tracker",
            &["--run-for-s", "120", "--deadline-ms", "10000"],
        ),
        &out.join("tracker.log"),
    );
    let db = out.join("recorder.sqlite");
    let _recorder = Proc::spawn(
        env!("CARGO_BIN_EXE_eagermot-recorder"),
        &node(
            "recorder",
            &["--run-for-s", "120", "--db", db.to_str().unwrap()],
        ),
        &out.join("recorder.log"),
    );
    let mut lidar = node("north-lidar", &[]);
    lidar.extend(lockstep_replay(&data, "0014", "30"));
    let (rc, _) = Proc::spawn(LIDAR, &lidar, &out.join("lidar.log")).wait(Duration::from_secs(90));
    let st = site_status(&rt, &client_args("monitor", port), "north");
    assert_eq!(
        rc,
        0,
        "the LiDAR under the ACL, see {}: {st:?}",
        out.display()
    );
    assert_eq!(st.len(), 1, "the monitor reads the status");
    assert_eq!(
        (st[0].steps, st[0].lidar_batches),
        (106, 106),
        "{:?}",
        st[0]
    );
    // The recorder, logged in as its role, recorded every frame and answers a monitor.
    let recorded = rt.block_on(async {
        let s = ztimeout!(client_args("monitor", port).open()).expect("session");
        let keys = eagermot::net::Keys::new("eagermot", "north");
        let mut frames = Vec::new();
        for _ in 0..100 {
            let q = eagermot::net::monitor::query_recorded(
                &s,
                &keys,
                "since=0",
                Duration::from_secs(3),
            );
            frames = ztimeout!(q).expect("the recorder's answer");
            if frames.len() >= 106 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        ztimeout!(s.close()).ok();
        frames
    });
    assert_eq!(
        recorded.len(),
        106,
        "the recorder under the ACL, see {}",
        out.display()
    );
    rt.block_on(async { ztimeout!(router.close()).ok() });
}
