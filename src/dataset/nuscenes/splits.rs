//! The devkit's predefined scene splits that the simulator names its scenes after
//! (docs/nuscenes.md §2, §5.2): the scene names of `mini_train`, `mini_val` and `val`, in the
//! devkit's order, and the version folder each needs.
//!
//! The lists are facts copied from nuscenes-devkit 1.2.0 (`nuscenes/utils/splits.py`); the
//! devkit's `load_gt` asserts that `val` is evaluated on a version ending in `trainval` and the
//! minis on one ending in `mini`.

/// `mini_train`: the 8 scenes of `v1.0-mini` for training.
pub const MINI_TRAIN: [&str; 8] = [
    "scene-0061",
    "scene-0553",
    "scene-0655",
    "scene-0757",
    "scene-0796",
    "scene-1077",
    "scene-1094",
    "scene-1100",
];

/// `mini_val`: the 2 scenes of `v1.0-mini` for validation.
pub const MINI_VAL: [&str; 2] = ["scene-0103", "scene-0916"];

/// `val`: the 150 validation scenes of `v1.0-trainval`, in the devkit's order.
pub const VAL: [&str; 150] = [
    "scene-0003",
    "scene-0012",
    "scene-0013",
    "scene-0014",
    "scene-0015",
    "scene-0016",
    "scene-0017",
    "scene-0018",
    "scene-0035",
    "scene-0036",
    "scene-0038",
    "scene-0039",
    "scene-0092",
    "scene-0093",
    "scene-0094",
    "scene-0095",
    "scene-0096",
    "scene-0097",
    "scene-0098",
    "scene-0099",
    "scene-0100",
    "scene-0101",
    "scene-0102",
    "scene-0103",
    "scene-0104",
    "scene-0105",
    "scene-0106",
    "scene-0107",
    "scene-0108",
    "scene-0109",
    "scene-0110",
    "scene-0221",
    "scene-0268",
    "scene-0269",
    "scene-0270",
    "scene-0271",
    "scene-0272",
    "scene-0273",
    "scene-0274",
    "scene-0275",
    "scene-0276",
    "scene-0277",
    "scene-0278",
    "scene-0329",
    "scene-0330",
    "scene-0331",
    "scene-0332",
    "scene-0344",
    "scene-0345",
    "scene-0346",
    "scene-0519",
    "scene-0520",
    "scene-0521",
    "scene-0522",
    "scene-0523",
    "scene-0524",
    "scene-0552",
    "scene-0553",
    "scene-0554",
    "scene-0555",
    "scene-0556",
    "scene-0557",
    "scene-0558",
    "scene-0559",
    "scene-0560",
    "scene-0561",
    "scene-0562",
    "scene-0563",
    "scene-0564",
    "scene-0565",
    "scene-0625",
    "scene-0626",
    "scene-0627",
    "scene-0629",
    "scene-0630",
    "scene-0632",
    "scene-0633",
    "scene-0634",
    "scene-0635",
    "scene-0636",
    "scene-0637",
    "scene-0638",
    "scene-0770",
    "scene-0771",
    "scene-0775",
    "scene-0777",
    "scene-0778",
    "scene-0780",
    "scene-0781",
    "scene-0782",
    "scene-0783",
    "scene-0784",
    "scene-0794",
    "scene-0795",
    "scene-0796",
    "scene-0797",
    "scene-0798",
    "scene-0799",
    "scene-0800",
    "scene-0802",
    "scene-0904",
    "scene-0905",
    "scene-0906",
    "scene-0907",
    "scene-0908",
    "scene-0909",
    "scene-0910",
    "scene-0911",
    "scene-0912",
    "scene-0913",
    "scene-0914",
    "scene-0915",
    "scene-0916",
    "scene-0917",
    "scene-0919",
    "scene-0920",
    "scene-0921",
    "scene-0922",
    "scene-0923",
    "scene-0924",
    "scene-0925",
    "scene-0926",
    "scene-0927",
    "scene-0928",
    "scene-0929",
    "scene-0930",
    "scene-0931",
    "scene-0962",
    "scene-0963",
    "scene-0966",
    "scene-0967",
    "scene-0968",
    "scene-0969",
    "scene-0971",
    "scene-0972",
    "scene-1059",
    "scene-1060",
    "scene-1061",
    "scene-1062",
    "scene-1063",
    "scene-1064",
    "scene-1065",
    "scene-1066",
    "scene-1067",
    "scene-1068",
    "scene-1069",
    "scene-1070",
    "scene-1071",
    "scene-1072",
    "scene-1073",
];

/// The splits known here: (name, version folder they need, scene names).
const SPLITS: [(&str, &str, &[&str]); 3] = [
    ("val", "v1.0-trainval", &VAL),
    ("mini_val", "v1.0-mini", &MINI_VAL),
    ("mini_train", "v1.0-mini", &MINI_TRAIN),
];

/// The scene names of a split (`val`, `mini_val`, `mini_train`), in the devkit's order;
/// `None` for any other name.
pub fn scene_names(split: &str) -> Option<&'static [&'static str]> {
    SPLITS.iter().find(|s| s.0 == split).map(|s| s.2)
}

/// The version folder the devkit evaluates a split on (`v1.0-trainval` for `val`,
/// `v1.0-mini` for the minis); `None` for any other name.
pub fn version_of(split: &str) -> Option<&'static str> {
    SPLITS.iter().find(|s| s.0 == split).map(|s| s.1)
}

/// Whether the devkit accepts `version` for `split`: its name ends like the split's version
/// (`trainval` for `val`, `mini` for the minis; devkit: eval/common/loaders.py, `load_gt`).
/// `false` for a split not known here.
pub fn version_fits(split: &str, version: &str) -> bool {
    version_of(split)
        .and_then(|v| v.rsplit('-').next())
        .is_some_and(|end| version.ends_with(end))
}

/// The names of the splits known here, for messages.
pub fn known() -> [&'static str; 3] {
    SPLITS.map(|s| s.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lists_are_the_devkits_and_distinct() {
        assert_eq!(scene_names("val").map(<[_]>::len), Some(150));
        assert_eq!(
            scene_names("mini_val"),
            Some(&["scene-0103", "scene-0916"][..])
        );
        assert_eq!(scene_names("mini_train").map(<[_]>::len), Some(8));
        assert_eq!(scene_names("train"), None);
        assert_eq!(version_of("val"), Some("v1.0-trainval"));
        assert_eq!(version_of("mini_train"), Some("v1.0-mini"));
        assert!(version_fits("val", "v1.0-trainval") && version_fits("mini_val", "v1.0-mini"));
        assert!(!version_fits("val", "v1.0-mini") && !version_fits("train", "v1.0-trainval"));
        for (_, _, names) in SPLITS {
            let mut v = names.to_vec();
            v.sort_unstable();
            v.dedup();
            assert_eq!(v.len(), names.len());
        }
        // The devkit's val list starts and ends like this.
        assert_eq!((VAL[0], VAL[149]), ("scene-0003", "scene-1073"));
    }
}
