//! KITTI tracking's train/val split (the usual 3D-MOT one) and split names on the command line.

use crate::error::{Error, Result};

/// The usual 3D-MOT validation split.
pub const VAL: [&str; 11] = [
    "0001", "0006", "0008", "0010", "0012", "0013", "0014", "0015", "0016", "0018", "0019",
];
/// The usual 3D-MOT training split.
pub const TRAIN: [&str; 10] = [
    "0000", "0002", "0003", "0004", "0005", "0007", "0009", "0011", "0017", "0020",
];

/// Sequence names of a split: `val`, `train`, `all` (0000–0020) or a comma-separated list of
/// sequence numbers (`0001,0006`; `1,6` is accepted and zero-padded).
pub fn split(name: &str) -> Result<Vec<String>> {
    let name = name.trim();
    match name.to_ascii_lowercase().as_str() {
        "val" => return Ok(VAL.iter().map(|s| s.to_string()).collect()),
        "train" => return Ok(TRAIN.iter().map(|s| s.to_string()).collect()),
        "all" => return Ok((0..=20).map(|i| format!("{i:04}")).collect()),
        _ => {}
    }
    let mut out = Vec::new();
    for part in name.split(',') {
        let p = part.trim();
        if p.is_empty() || p.len() > 4 || !p.bytes().all(|b| b.is_ascii_digit()) {
            return Err(Error::Config(format!(
                "bad split {name:?}: expected val, train, all or a list like 0001,0006"
            )));
        }
        let s = format!("{p:0>4}");
        if !out.contains(&s) {
            out.push(s);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits() {
        assert_eq!(split("val").unwrap().len(), 11);
        assert_eq!(split("train").unwrap().len(), 10);
        let all = split("all").unwrap();
        assert_eq!(all.len(), 21);
        assert_eq!(all[0], "0000");
        assert_eq!(all[20], "0020");
        assert_eq!(
            split("0001,0006").unwrap(),
            vec!["0001".to_string(), "0006".to_string()]
        );
        assert_eq!(split(" 1, 6 ").unwrap(), vec!["0001", "0006"]);
        assert!(split("vall").is_err());
        assert!(split("0001,").is_err());
        assert!(split("12345").is_err());
    }
}
