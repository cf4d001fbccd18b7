//! Publishers for detector processes: a LiDAR detector publishes 3D batches, a camera detector
//! 2D batches (and answers its calibration query), each with a few lines of Rust:
//!
//! ```no_run
//! # async fn f() -> anyhow::Result<()> {
//! use eagermot::net::{Keys, ZenohArgs, publish::CameraPublisher};
//! use eagermot::net::wire::Box2DMsg;
//! # let camera: eagermot::tracking::geometry::Camera = unimplemented!();
//! let args = ZenohArgs::default();
//! let session = args.open().await?;
//! let mut cam = CameraPublisher::new(&session, &args.keys(), "front", camera).await?;
//! let boxes = vec![Box2DMsg { class: "car".into(), score: 0.9, bbox: [10.0, 20.0, 110.0, 90.0], mask: None }];
//! cam.publish(1_700_000_000_000_000_000, boxes).await?;
//! # Ok(()) }
//! ```

use super::convert::calib_from_camera;
use super::keys::Keys;
use crate::error::{Error, Result};
use crate::net::wire::{
    self, Box2DMsg, Box3DMsg, Boxes2DBatch, Boxes3DBatch, Pose, SCHEMA_VERSION,
};
use crate::tracking::geometry::Camera;
use zenoh::bytes::Encoding;

/// What both publishers share: the batch publisher, the next sequence number and the sensor's
/// liveliness token (`@alive/<role>/<sensor>`), held as long as the publisher lives (none for
/// a LiDAR made with [`LidarPublisher::without_token`]).
struct SensorPublisher {
    sensor: String,
    seq: u64,
    publisher: zenoh::pubsub::Publisher<'static>,
    _token: Option<zenoh::liveliness::LivelinessToken>,
}

impl SensorPublisher {
    async fn new(
        session: &zenoh::Session,
        key: String,
        token_key: Option<String>,
        sensor: &str,
    ) -> Result<Self> {
        let publisher = session
            .declare_publisher(key)
            .encoding(Encoding::APPLICATION_CBOR)
            .await
            .map_err(Error::zenoh)?;
        let token = match token_key {
            Some(k) => Some(
                session
                    .liveliness()
                    .declare_token(k)
                    .await
                    .map_err(Error::zenoh)?,
            ),
            None => None,
        };
        Ok(Self {
            sensor: sensor.to_string(),
            seq: 0,
            publisher,
            _token: token,
        })
    }

    /// Publishes the batch `make(sensor, seq)` and advances the sequence number.
    async fn put<T: wire::Message>(&mut self, make: impl FnOnce(String, u64) -> T) -> Result<u64> {
        let seq = self.seq;
        let batch = make(self.sensor.clone(), seq);
        self.publisher
            .put(wire::encode(&batch))
            .await
            .map_err(Error::zenoh)?;
        self.seq += 1;
        Ok(seq)
    }
}

/// Publishes one LiDAR's 3D detection batches on `<prefix>/<site>/lidar/<sensor>/boxes3d` and
/// holds its liveliness token.
pub struct LidarPublisher {
    inner: SensorPublisher,
}

impl LidarPublisher {
    pub async fn new(session: &zenoh::Session, keys: &Keys, sensor: &str) -> Result<Self> {
        let token = Some(keys.alive("lidar", sensor));
        let inner = SensorPublisher::new(session, keys.lidar_boxes(sensor), token, sensor).await?;
        Ok(Self { inner })
    }

    /// A LiDAR publisher that holds no liveliness token (a detector that declares none): the
    /// tracker then learns of a restart only from its sequence numbers (docs/wire.md §6).
    pub async fn without_token(
        session: &zenoh::Session,
        keys: &Keys,
        sensor: &str,
    ) -> Result<Self> {
        let inner = SensorPublisher::new(session, keys.lidar_boxes(sensor), None, sensor).await?;
        Ok(Self { inner })
    }

    /// Publishes one sweep's boxes (ego frame, REP-103) with the ego pose at capture time.
    pub async fn publish(
        &mut self,
        capture_ns: u64,
        ego_pose: Pose,
        boxes: Vec<Box3DMsg>,
    ) -> Result<u64> {
        self.inner
            .put(|sensor, seq| Boxes3DBatch {
                version: SCHEMA_VERSION,
                sensor,
                seq,
                capture_ns,
                frame_id: "base_link".into(),
                ego_pose,
                boxes,
                pose_frame: None,
            })
            .await
    }
}

/// Publishes one camera's 2D detection batches on `<prefix>/<site>/camera/<sensor>/boxes2d`,
/// answers `.../calib` with its calibration and holds its liveliness token.
pub struct CameraPublisher {
    inner: SensorPublisher,
    calib: tokio::task::JoinHandle<()>,
}

impl CameraPublisher {
    pub async fn new(
        session: &zenoh::Session,
        keys: &Keys,
        sensor: &str,
        mut camera: Camera,
    ) -> Result<Self> {
        camera.name = sensor.to_string();
        let q = session
            .declare_queryable(keys.camera_calib(sensor))
            .await
            .map_err(Error::zenoh)?;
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
        let inner = SensorPublisher::new(
            session,
            keys.camera_boxes(sensor),
            Some(keys.alive("camera", sensor)),
            sensor,
        )
        .await;
        match inner {
            Ok(inner) => Ok(Self { inner, calib }),
            Err(e) => {
                calib.abort();
                Err(e)
            }
        }
    }

    /// Publishes one image's 2D detections (an empty batch too: it tells the tracker that the
    /// camera saw nothing, rather than being late).
    pub async fn publish(&mut self, capture_ns: u64, boxes: Vec<Box2DMsg>) -> Result<u64> {
        self.inner
            .put(|sensor, seq| Boxes2DBatch {
                version: SCHEMA_VERSION,
                sensor,
                seq,
                capture_ns,
                boxes,
            })
            .await
    }
}

impl Drop for CameraPublisher {
    fn drop(&mut self) {
        self.calib.abort();
    }
}
