//! The sensors of one simulated site publishing from this process, as the node binaries do:
//! a LiDAR and the rig's cameras (the soak, the fleet scale run).

use crate::app::replay::{wait_for_status, wait_for_tracker};
use crate::error::Result;
use crate::net::ZenohArgs;
use crate::net::keys::Keys;
use crate::net::publish::{CameraPublisher, LidarPublisher};
use crate::tracking::geometry::Camera;
use std::time::Duration;

/// How the sensors of a site reach the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sessions {
    /// One Zenoh session per sensor, as separate node processes have.
    PerSensor,
    /// One session for all the site's sensors (one process for a site's detectors).
    PerSite,
}

/// A LiDAR and cameras with their sessions.
pub struct Sensors {
    pub lidar: LidarPublisher,
    pub cameras: Vec<CameraPublisher>,
    /// The LiDAR's session first.
    pub sessions: Vec<zenoh::Session>,
}

impl Sensors {
    /// Opens the sessions and declares the publishers (cameras answer their calibration);
    /// waits until the site's tracker is up and reports every camera alive.
    pub async fn open(
        args: &ZenohArgs,
        keys: &Keys,
        lidar: &str,
        cameras: &[Camera],
        sessions: Sessions,
        timeout: Duration,
    ) -> Result<Sensors> {
        let first = args.open().await?;
        wait_for_tracker(&first, keys, timeout).await?;
        let lidar = LidarPublisher::new(&first, keys, lidar).await?;
        let mut all = vec![first];
        let mut pubs = Vec::new();
        for cam in cameras {
            if sessions == Sessions::PerSensor {
                all.push(args.open().await?);
            }
            let s = &all[all.len() - 1];
            pubs.push(CameraPublisher::new(s, keys, &cam.name, cam.clone()).await?);
        }
        let n = pubs.len();
        wait_for_status(&all[0], keys, timeout, &format!("{n} live cameras"), |st| {
            st.cameras.iter().filter(|c| c.alive).count() >= n
        })
        .await?;
        Ok(Sensors {
            lidar,
            cameras: pubs,
            sessions: all,
        })
    }

    /// Closes every session.
    pub async fn close(self) {
        for s in self.sessions {
            let _ = s.close().await;
        }
    }
}
