//! Publishers for detector processes: a LiDAR detector publishes 3D batches, a camera detector
//! 2D batches (and answers its calibration query), each with a few lines of Rust:
//!
//! ```no_run
//! # async fn f() -> anyhow::Result<()> {
//! use eagermot::net::{Keys, ZenohArgs, publish::CameraPublisher};
//! use eagermot::wire::Box2DMsg;
//! # let camera: eagermot::geometry::Camera = unimplemented!();
//! let args = ZenohArgs::default();
//! let session = args.open().await?;
//! let mut cam = CameraPublisher::new(&session, &args.keys(), "front", camera).await?;
//! let boxes = vec![Box2DMsg { class: "car".into(), score: 0.9, bbox: [10.0, 20.0, 110.0, 90.0], mask: None }];
//! cam.publish(1_700_000_000_000_000_000, boxes).await?;
//! # Ok(()) }
//! ```

use super::keys::Keys;
use super::service::calib_from_camera;
use crate::geometry::Camera;
use crate::wire::{self, Box2DMsg, Box3DMsg, Boxes2DBatch, Boxes3DBatch, Pose, SCHEMA_VERSION};
use anyhow::{Result, anyhow};
use zenoh::bytes::Encoding;

/// Publishes one LiDAR's 3D detection batches on `<prefix>/<site>/lidar/<sensor>/boxes3d` and
/// holds its liveliness token.
pub struct LidarPublisher {
    sensor: String,
    seq: u64,
    publisher: zenoh::pubsub::Publisher<'static>,
    _token: zenoh::liveliness::LivelinessToken,
}

impl LidarPublisher {
    pub async fn new(session: &zenoh::Session, keys: &Keys, sensor: &str) -> Result<Self> {
        let publisher = session
            .declare_publisher(keys.lidar_boxes(sensor))
            .encoding(Encoding::APPLICATION_CBOR)
            .await
            .map_err(|e| anyhow!("{e}"))?;
        let token = session
            .liveliness()
            .declare_token(keys.alive("lidar", sensor))
            .await
            .map_err(|e| anyhow!("{e}"))?;
        Ok(Self {
            sensor: sensor.to_string(),
            seq: 0,
            publisher,
            _token: token,
        })
    }

    /// Publishes one sweep's boxes (ego frame, REP-103) with the ego pose at capture time.
    pub async fn publish(
        &mut self,
        capture_ns: u64,
        ego_pose: Pose,
        boxes: Vec<Box3DMsg>,
    ) -> Result<u64> {
        let seq = self.seq;
        let b = Boxes3DBatch {
            version: SCHEMA_VERSION,
            sensor: self.sensor.clone(),
            seq,
            capture_ns,
            frame_id: "base_link".into(),
            ego_pose,
            boxes,
        };
        self.publisher
            .put(wire::encode(&b))
            .await
            .map_err(|e| anyhow!("{e}"))?;
        self.seq += 1;
        Ok(seq)
    }
}

/// Publishes one camera's 2D detection batches on `<prefix>/<site>/camera/<sensor>/boxes2d`,
/// answers `.../calib` with its calibration and holds its liveliness token.
pub struct CameraPublisher {
    sensor: String,
    seq: u64,
    publisher: zenoh::pubsub::Publisher<'static>,
    _calib: tokio::task::JoinHandle<()>,
    _token: zenoh::liveliness::LivelinessToken,
}

impl CameraPublisher {
    pub async fn new(
        session: &zenoh::Session,
        keys: &Keys,
        sensor: &str,
        mut camera: Camera,
    ) -> Result<Self> {
        camera.name = sensor.to_string();
        let publisher = session
            .declare_publisher(keys.camera_boxes(sensor))
            .encoding(Encoding::APPLICATION_CBOR)
            .await
            .map_err(|e| anyhow!("{e}"))?;
        let q = session
            .declare_queryable(keys.camera_calib(sensor))
            .await
            .map_err(|e| anyhow!("{e}"))?;
        let key = keys.camera_calib(sensor);
        let bytes = wire::encode(&calib_from_camera(&camera));
        let calib = tokio::spawn(async move {
            while let Ok(query) = q.recv_async().await {
                let _ = query
                    .reply(&key, bytes.clone())
                    .encoding(Encoding::APPLICATION_CBOR)
                    .await;
            }
        });
        let token = session
            .liveliness()
            .declare_token(keys.alive("camera", sensor))
            .await
            .map_err(|e| anyhow!("{e}"))?;
        Ok(Self {
            sensor: sensor.to_string(),
            seq: 0,
            publisher,
            _calib: calib,
            _token: token,
        })
    }

    /// Publishes one image's 2D detections (an empty batch too: it tells the tracker that the
    /// camera saw nothing, rather than being late).
    pub async fn publish(&mut self, capture_ns: u64, boxes: Vec<Box2DMsg>) -> Result<u64> {
        let seq = self.seq;
        let b = Boxes2DBatch {
            version: SCHEMA_VERSION,
            sensor: self.sensor.clone(),
            seq,
            capture_ns,
            boxes,
        };
        self.publisher
            .put(wire::encode(&b))
            .await
            .map_err(|e| anyhow!("{e}"))?;
        self.seq += 1;
        Ok(seq)
    }
}

impl Drop for CameraPublisher {
    fn drop(&mut self) {
        self._calib.abort();
    }
}
