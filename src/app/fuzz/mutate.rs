//! Mutations of a seed input: byte-level ones for any input, and structure-aware ones that
//! parse the seed as what it is (a CBOR message, a JSON document, lines of text) and change
//! one part of it: a number made extreme or not a number, a value of another type, a field
//! dropped, duplicated or unknown, an array made huge, a nesting made deep, a token of a line
//! replaced.

use crate::dataset::sim::rng::Rng;

/// How a target's inputs are structured, for the structure-aware mutations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    Cbor,
    Json,
    Text,
}

/// Numbers that break parsers and checks.
const EXTREME_F64: [f64; 10] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MAX,
    f64::MIN,
    f64::MIN_POSITIVE,
    -0.0,
    1e300,
    -1.0,
    5e-324,
];
const EXTREME_I128: [i128; 8] = [
    0,
    -1,
    1,
    u64::MAX as i128,
    i64::MIN as i128,
    u32::MAX as i128 + 1,
    i32::MIN as i128,
    1 << 53,
];
const EXTREME_TOKENS: [&str; 18] = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e309",
    "-1e309",
    "-0",
    "",
    "18446744073709551616",
    "-9223372036854775809",
    "-1",
    "0x10",
    "1_000",
    "DontCare",
    "\u{0}",
    "é",
    "\"",
    "[[[[[[[[",
];

/// One to four stacked mutations of `seed` (`other`: a second seed to splice from).
pub fn mutate(rng: &mut Rng, shape: Shape, seed: &[u8], other: &[u8]) -> Vec<u8> {
    let mut v = seed.to_vec();
    // Half the inputs carry one mutation (most of them still decode far enough to reach the
    // checks), the others two to four.
    let n = if below(rng, 2) == 0 {
        1
    } else {
        2 + below(rng, 3)
    };
    for _ in 0..n {
        v = match below(rng, 3) {
            0 => structured(rng, shape, &v).unwrap_or_else(|| bytes(rng, &v, other)),
            _ if shape != Shape::Cbor && below(rng, 2) == 0 => text(rng, &v),
            _ => bytes(rng, &v, other),
        };
        v.truncate(MAX_INPUT);
    }
    v
}

/// Uniform in `0..n` (`n ≥ 1`).
pub fn below(rng: &mut Rng, n: usize) -> usize {
    (rng.next_u64() % n.max(1) as u64) as usize
}

/// A byte-level mutation: a bit flipped, a byte set, bytes inserted, a range removed or
/// repeated, the end cut, a piece of the other seed spliced in, 8 bytes of an extreme number.
pub fn bytes(rng: &mut Rng, v: &[u8], other: &[u8]) -> Vec<u8> {
    let mut v = v.to_vec();
    let len = v.len();
    let at = below(rng, len + 1);
    match below(rng, 8) {
        0 if len > 0 => {
            let i = below(rng, len);
            v[i] ^= 1 << below(rng, 8);
        }
        1 if len > 0 => {
            let i = below(rng, len);
            v[i] = [0x00, 0xff, 0x7f, 0x80, 0x9f, 0xbf, 0x1b, 0xfb, 0xf6, 0x3b][below(rng, 10)];
        }
        2 => {
            let k = 1 + below(rng, 16);
            let ins: Vec<u8> = (0..k).map(|_| rng.next_u64() as u8).collect();
            v.splice(at..at, ins);
        }
        3 if len > 0 => {
            let end = (at + 1 + below(rng, 64)).min(len);
            v.drain(at.min(len - 1)..end);
        }
        4 if len > 0 => {
            let end = (at + 1 + below(rng, 64)).min(len);
            let piece = v[at.min(len - 1)..end].to_vec();
            let reps = 1 + below(rng, 8);
            for _ in 0..reps {
                v.splice(at..at, piece.iter().copied());
            }
        }
        5 => v.truncate(at),
        6 if !other.is_empty() => {
            let from = below(rng, other.len());
            let end = (from + 1 + below(rng, 256)).min(other.len());
            v.splice(at..at, other[from..end].iter().copied());
        }
        _ => {
            let x = EXTREME_F64[below(rng, EXTREME_F64.len())].to_be_bytes();
            let at = at.min(len.saturating_sub(8));
            for (k, b) in x.iter().enumerate() {
                if let Some(slot) = v.get_mut(at + k) {
                    *slot = *b;
                }
            }
        }
    }
    v
}

/// A text mutation: a whitespace- or comma-separated token of a line replaced, removed or
/// repeated, or a line removed, repeated or swapped.
pub fn text(rng: &mut Rng, v: &[u8]) -> Vec<u8> {
    let s = String::from_utf8_lossy(v);
    let mut lines: Vec<String> = s.lines().map(str::to_string).collect();
    if lines.is_empty() {
        return EXTREME_TOKENS[below(rng, EXTREME_TOKENS.len())].into();
    }
    let i = below(rng, lines.len());
    match below(rng, 6) {
        0 => {
            lines.remove(i);
        }
        1 => {
            let l = lines[i].clone();
            lines.insert(i, l);
        }
        2 => {
            let j = below(rng, lines.len());
            lines.swap(i, j);
        }
        _ => lines[i] = token_mutation(rng, &lines[i]),
    }
    let mut out = lines.join("\n");
    out.push('\n');
    out.into_bytes()
}

/// One token of a line replaced by an extreme one, removed, or repeated.
fn token_mutation(rng: &mut Rng, line: &str) -> String {
    let sep = if line.contains(',') { ',' } else { ' ' };
    let mut toks: Vec<String> = line.split(sep).map(str::to_string).collect();
    let k = below(rng, toks.len());
    match below(rng, 4) {
        0 => {
            toks.remove(k);
        }
        1 => {
            let t = toks[k].clone();
            toks.insert(k, t);
        }
        _ => toks[k] = EXTREME_TOKENS[below(rng, EXTREME_TOKENS.len())].into(),
    }
    toks.join(&sep.to_string())
}

/// A structure-aware mutation, or `None` when the input does not parse as its shape.
fn structured(rng: &mut Rng, shape: Shape, v: &[u8]) -> Option<Vec<u8>> {
    match shape {
        Shape::Cbor => {
            let mut value: ciborium::Value = ciborium::from_reader(v).ok()?;
            let target = below(rng, count_cbor(&value));
            mutate_cbor_at(rng, &mut value, &mut { target });
            let mut out = Vec::new();
            ciborium::into_writer(&value, &mut out).ok()?;
            Some(out)
        }
        Shape::Json => {
            let mut value: serde_json::Value = serde_json::from_slice(v).ok()?;
            let target = below(rng, count_json(&value));
            mutate_json_at(rng, &mut value, &mut { target });
            serde_json::to_vec(&value).ok()
        }
        Shape::Text => Some(text(rng, v)),
    }
}

/// The length of a "huge" array of an item of `size` bytes: 20 000 to 40 000 items, fewer for
/// big items so that the array stays under [`MAX_GROWTH`] bytes (the fuzzer's own memory is
/// not the decoder's).
fn huge(rng: &mut Rng, size: usize) -> usize {
    (20_000 + below(rng, 20_000))
        .min(MAX_GROWTH / size.max(1))
        .max(2)
}

/// The most bytes one mutation may add to an input's tree.
const MAX_GROWTH: usize = 2 << 20;

/// The largest mutated input, bytes (a longer one is cut).
pub const MAX_INPUT: usize = 16 << 20;

fn count_cbor(v: &ciborium::Value) -> usize {
    use ciborium::Value as V;
    1 + match v {
        V::Array(a) => a.iter().map(count_cbor).sum(),
        V::Map(m) => m.iter().map(|(_, x)| count_cbor(x)).sum(),
        V::Tag(_, x) => count_cbor(x),
        _ => 0,
    }
}

/// Replaces the `*left`-th node (pre-order) of `v`; returns true once done.
fn mutate_cbor_at(rng: &mut Rng, v: &mut ciborium::Value, left: &mut usize) -> bool {
    use ciborium::Value as V;
    if *left == 0 {
        *v = cbor_mutant(rng, v);
        return true;
    }
    *left -= 1;
    match v {
        V::Array(a) => a.iter_mut().any(|x| mutate_cbor_at(rng, x, left)),
        V::Map(m) => m.iter_mut().any(|(_, x)| mutate_cbor_at(rng, x, left)),
        V::Tag(_, x) => mutate_cbor_at(rng, x, left),
        _ => false,
    }
}

/// A replacement for a CBOR node: an extreme number, another type, a map with a field
/// dropped, repeated or unknown, a huge array, a deep nesting.
fn cbor_mutant(rng: &mut Rng, v: &ciborium::Value) -> ciborium::Value {
    use ciborium::Value as V;
    match (below(rng, 9), v) {
        (0, V::Map(m)) if !m.is_empty() => {
            let mut m = m.clone();
            m.remove(below(rng, m.len()));
            V::Map(m)
        }
        (1, V::Map(m)) if !m.is_empty() => {
            let mut m = m.clone();
            let e = m[below(rng, m.len())].clone();
            m.push(e);
            V::Map(m)
        }
        (2, V::Map(m)) => {
            let mut m = m.clone();
            m.push((V::Text("unknown_field".into()), V::Integer(7.into())));
            V::Map(m)
        }
        (3, V::Array(a)) if !a.is_empty() => {
            let item = a[below(rng, a.len())].clone();
            let mut enc = Vec::new();
            let size = ciborium::into_writer(&item, &mut enc).map_or(MAX_GROWTH, |()| enc.len());
            let n = huge(rng, size);
            V::Array(vec![item; n])
        }
        (4, _) => {
            let mut x = V::Integer(1.into());
            for _ in 0..(100 + below(rng, 5000)) {
                x = V::Array(vec![x]);
            }
            x
        }
        (5, _) => V::Float(EXTREME_F64[below(rng, EXTREME_F64.len())]),
        (6, _) => {
            let i = EXTREME_I128[below(rng, EXTREME_I128.len())];
            ciborium::value::Integer::try_from(i)
                .map(V::Integer)
                .unwrap_or(V::Null)
        }
        (7, _) => [
            V::Null,
            V::Bool(true),
            V::Text(String::new()),
            V::Text("x".repeat(100_000)),
            V::Bytes(vec![0; 64]),
            V::Array(vec![]),
            V::Map(vec![]),
        ][below(rng, 7)]
        .clone(),
        _ => V::Text(EXTREME_TOKENS[below(rng, EXTREME_TOKENS.len())].into()),
    }
}

fn count_json(v: &serde_json::Value) -> usize {
    use serde_json::Value as V;
    1 + match v {
        V::Array(a) => a.iter().map(count_json).sum(),
        V::Object(m) => m.values().map(count_json).sum(),
        _ => 0,
    }
}

fn mutate_json_at(rng: &mut Rng, v: &mut serde_json::Value, left: &mut usize) -> bool {
    use serde_json::Value as V;
    if *left == 0 {
        *v = json_mutant(rng, v);
        return true;
    }
    *left -= 1;
    match v {
        V::Array(a) => a.iter_mut().any(|x| mutate_json_at(rng, x, left)),
        V::Object(m) => m.values_mut().any(|x| mutate_json_at(rng, x, left)),
        _ => false,
    }
}

/// A replacement for a JSON node (as [`cbor_mutant`]; JSON has no NaN, so extreme numbers
/// are huge, tiny or negative ones, and text where a number belongs).
fn json_mutant(rng: &mut Rng, v: &serde_json::Value) -> serde_json::Value {
    use serde_json::{Value as V, json};
    match (below(rng, 8), v) {
        (0, V::Object(m)) if !m.is_empty() => {
            let mut m = m.clone();
            let k = m
                .keys()
                .nth(below(rng, m.len()))
                .cloned()
                .unwrap_or_default();
            m.remove(&k);
            V::Object(m)
        }
        (1, V::Object(m)) => {
            let mut m = m.clone();
            m.insert("unknown_field".into(), json!(7));
            V::Object(m)
        }
        (2, V::Array(a)) if !a.is_empty() => {
            let item = a[below(rng, a.len())].clone();
            let size = serde_json::to_vec(&item).map_or(MAX_GROWTH, |v| v.len());
            let n = huge(rng, size);
            V::Array(vec![item; n])
        }
        (3, _) => {
            let mut x = json!(1);
            for _ in 0..(50 + below(rng, 500)) {
                x = json!([x]);
            }
            x
        }
        (4, _) => [
            json!(1e308),
            json!(-1e308),
            json!(5e-324),
            json!(-1),
            json!(u64::MAX),
            json!(i64::MIN),
            json!(0),
        ][below(rng, 7)]
        .clone(),
        (5, _) => [
            V::Null,
            json!(true),
            json!(""),
            json!("x".repeat(100_000)),
            json!([]),
            json!({}),
        ][below(rng, 6)]
        .clone(),
        _ => json!(EXTREME_TOKENS[below(rng, EXTREME_TOKENS.len())]),
    }
}
