//! The seven classes of the nuScenes tracking challenge and how the dataset's categories map to
//! them (docs/nuscenes.md §3.1, as the devkit maps them).

use serde::{Deserialize, Serialize};

/// A nuScenes tracking class. The order is the devkit's evaluation order (sorted by name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NuClass {
    Bicycle,
    Bus,
    Car,
    Motorcycle,
    Pedestrian,
    Trailer,
    Truck,
}

impl NuClass {
    /// All seven, in evaluation order.
    pub const ALL: [NuClass; 7] = [
        NuClass::Bicycle,
        NuClass::Bus,
        NuClass::Car,
        NuClass::Motorcycle,
        NuClass::Pedestrian,
        NuClass::Trailer,
        NuClass::Truck,
    ];

    /// The name in submissions (`tracking_name`, `detection_name`).
    pub fn name(self) -> &'static str {
        match self {
            NuClass::Bicycle => "bicycle",
            NuClass::Bus => "bus",
            NuClass::Car => "car",
            NuClass::Motorcycle => "motorcycle",
            NuClass::Pedestrian => "pedestrian",
            NuClass::Trailer => "trailer",
            NuClass::Truck => "truck",
        }
    }

    /// A tracking class by its submission name; `None` for any other name (the detection-only
    /// classes `construction_vehicle`, `traffic_cone`, `barrier` included).
    pub fn from_name(name: &str) -> Option<NuClass> {
        NuClass::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The tracking class of a dataset category (`vehicle.bus.rigid` → bus); `None` for the
    /// categories the tracking challenge does not evaluate.
    pub fn from_category(category: &str) -> Option<NuClass> {
        Some(match category {
            "vehicle.bicycle" => NuClass::Bicycle,
            "vehicle.bus.bendy" | "vehicle.bus.rigid" => NuClass::Bus,
            "vehicle.car" => NuClass::Car,
            "vehicle.motorcycle" => NuClass::Motorcycle,
            "human.pedestrian.adult"
            | "human.pedestrian.child"
            | "human.pedestrian.construction_worker"
            | "human.pedestrian.police_officer" => NuClass::Pedestrian,
            "vehicle.trailer" => NuClass::Trailer,
            "vehicle.truck" => NuClass::Truck,
            _ => return None,
        })
    }

    /// The evaluation range from the ego vehicle (`class_range` of `tracking_nips_2019`), m.
    pub fn eval_range(self) -> f64 {
        match self {
            NuClass::Car | NuClass::Truck | NuClass::Bus | NuClass::Trailer => 50.0,
            NuClass::Pedestrian | NuClass::Motorcycle | NuClass::Bicycle => 40.0,
        }
    }
}

impl std::fmt::Display for NuClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn categories_map_as_the_devkit_maps_them() {
        assert_eq!(
            NuClass::from_category("vehicle.bus.bendy"),
            Some(NuClass::Bus)
        );
        assert_eq!(
            NuClass::from_category("human.pedestrian.police_officer"),
            Some(NuClass::Pedestrian)
        );
        for other in [
            "vehicle.construction",
            "movable_object.barrier",
            "human.pedestrian.stroller",
            "static_object.bicycle_rack",
            "vehicle.emergency.police",
        ] {
            assert_eq!(NuClass::from_category(other), None, "{other}");
        }
        for c in NuClass::ALL {
            assert_eq!(NuClass::from_name(c.name()), Some(c));
        }
        assert_eq!(NuClass::from_name("barrier"), None);
        let mut sorted = NuClass::ALL;
        sorted.sort_by_key(|c| c.name());
        assert_eq!(sorted, NuClass::ALL);
    }
}
