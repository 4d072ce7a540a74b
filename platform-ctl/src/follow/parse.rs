//! One datagram (or line) of a pose stream, parsed: six comma-separated numbers or a JSON
//! object, checked for everything a sender can get wrong before a value is used.

use std::fmt;

/// What the six numbers of a datagram are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// `x,y,z,roll,pitch,yaw` in mm and degrees, or a JSON object with those keys.
    Pose,
    /// Six leg strokes in mm (leg 1 to 6), or a JSON object `{"legs": [six numbers]}`.
    Legs,
}

/// Why a datagram was dropped; every one is counted by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// The bytes are not UTF-8.
    NotUtf8,
    /// Longer than a datagram the follower reads whole.
    TooLong,
    /// Not six comma-separated fields (or a JSON `legs` array of another length).
    FieldCount,
    /// A field that is not a number (or JSON that does not parse, or a non-number value).
    NotANumber,
    /// A NaN or infinite value.
    NotFinite,
    /// A pose or strokes outside the workspace, when out-of-workspace targets are dropped.
    Unreachable,
    /// Values no platform can have, whatever the policy: an angle beyond ±180°, the plate at
    /// or below the base, or a stroke outside the leg's range.
    OutOfRange,
}

impl Rejection {
    /// Every reason, in the order the counters print them.
    pub const ALL: [Rejection; 7] = [
        Rejection::NotUtf8,
        Rejection::TooLong,
        Rejection::FieldCount,
        Rejection::NotANumber,
        Rejection::NotFinite,
        Rejection::Unreachable,
        Rejection::OutOfRange,
    ];

    /// The reason's name in the summary.
    pub fn name(self) -> &'static str {
        match self {
            Rejection::NotUtf8 => "not utf-8",
            Rejection::TooLong => "too long",
            Rejection::FieldCount => "field count",
            Rejection::NotANumber => "not a number",
            Rejection::NotFinite => "not finite",
            Rejection::Unreachable => "unreachable",
            Rejection::OutOfRange => "out of range",
        }
    }

    /// Index in [`Rejection::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Keys of a JSON pose, in [`crate::pose::Pose::to_array`] order.
pub const POSE_KEYS: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

/// The six numbers of one datagram, as sent (mm and degrees for a pose, mm for strokes).
pub fn parse_datagram(bytes: &[u8], kind: InputKind) -> Result<[f64; 6], Rejection> {
    let text = std::str::from_utf8(bytes).map_err(|_| Rejection::NotUtf8)?;
    let text = text.trim();
    let values = if text.starts_with('{') {
        parse_json(text, kind)?
    } else {
        parse_csv(text)?
    };
    if values.iter().all(|v| v.is_finite()) {
        Ok(values)
    } else {
        Err(Rejection::NotFinite)
    }
}

fn parse_csv(text: &str) -> Result<[f64; 6], Rejection> {
    let mut out = [0.0; 6];
    let mut n = 0;
    for field in text.split(',') {
        if n == 6 {
            return Err(Rejection::FieldCount);
        }
        // `f64::from_str` takes "NaN" and "inf": they parse here and are refused as not finite.
        out[n] = field.trim().parse().map_err(|_| Rejection::NotANumber)?;
        n += 1;
    }
    if n == 6 {
        Ok(out)
    } else {
        Err(Rejection::FieldCount)
    }
}

fn parse_json(text: &str, kind: InputKind) -> Result<[f64; 6], Rejection> {
    // JSON has no NaN or infinity, and serde_json refuses a number beyond f64: both are
    // "not a number" here, as is any other syntax error.
    let value: serde_json::Value = serde_json::from_str(text).map_err(|_| Rejection::NotANumber)?;
    let object = value.as_object().ok_or(Rejection::NotANumber)?;
    let number = |v: &serde_json::Value| v.as_f64().ok_or(Rejection::NotANumber);
    let mut out = [0.0; 6];
    match kind {
        InputKind::Pose => {
            // A missing key is 0; keys the follower does not know (a sender's timestamp) are
            // ignored.
            for (slot, key) in out.iter_mut().zip(POSE_KEYS) {
                if let Some(v) = object.get(key) {
                    *slot = number(v)?;
                }
            }
        }
        InputKind::Legs => {
            let legs = object
                .get("legs")
                .and_then(serde_json::Value::as_array)
                .ok_or(Rejection::FieldCount)?;
            if legs.len() != 6 {
                return Err(Rejection::FieldCount);
            }
            for (slot, v) in out.iter_mut().zip(legs) {
                *slot = number(v)?;
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn six_numbers_and_json_give_the_same_pose() {
        let csv = parse_datagram(b"1, 2,3,-4,5.5,6e0\n", InputKind::Pose).unwrap();
        assert_eq!(csv, [1.0, 2.0, 3.0, -4.0, 5.5, 6.0]);
        let json = parse_datagram(
            br#"{"x":1,"y":2,"z":3,"roll":-4,"pitch":5.5,"yaw":6,"t":17}"#,
            InputKind::Pose,
        )
        .unwrap();
        assert_eq!(json, csv);
        // A missing key is 0.
        assert_eq!(
            parse_datagram(br#"{"z": -7.5}"#, InputKind::Pose).unwrap(),
            [0.0, 0.0, -7.5, 0.0, 0.0, 0.0]
        );
        assert_eq!(
            parse_datagram(br#"{"legs":[1,2,3,4,5,6]}"#, InputKind::Legs).unwrap(),
            [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
        );
    }

    #[test]
    fn every_kind_of_garbage_is_refused_with_its_reason() {
        let cases: &[(&[u8], Rejection)] = &[
            (b"\xff\xfe1,2,3,4,5,6", Rejection::NotUtf8),
            (b"1,2,3,4,5", Rejection::FieldCount),
            (b"1,2,3,4,5,6,7", Rejection::FieldCount),
            (b"", Rejection::NotANumber),
            (b"1,2,three,4,5,6", Rejection::NotANumber),
            (b"1,2,,4,5,6", Rejection::NotANumber),
            (b"1,2,NaN,4,5,6", Rejection::NotFinite),
            (b"1,2,inf,4,5,6", Rejection::NotFinite),
            (b"1,2,-infinity,4,5,6", Rejection::NotFinite),
            (b"1e999,2,3,4,5,6", Rejection::NotFinite),
            (br#"{"z": "ten"}"#, Rejection::NotANumber),
            (br#"{"z": null}"#, Rejection::NotANumber),
            (br#"{"z": NaN}"#, Rejection::NotANumber),
            (br#"{"z": 1e999}"#, Rejection::NotANumber),
            (br#"{"z": 1"#, Rejection::NotANumber),
            (br#"[1,2,3,4,5,6]"#, Rejection::NotANumber),
        ];
        for (bytes, want) in cases {
            assert_eq!(
                parse_datagram(bytes, InputKind::Pose),
                Err(*want),
                "{:?}",
                String::from_utf8_lossy(bytes)
            );
        }
        assert_eq!(
            parse_datagram(br#"{"legs":[1,2,3]}"#, InputKind::Legs),
            Err(Rejection::FieldCount)
        );
        assert_eq!(
            parse_datagram(br#"{"legs":[1,2,3,4,5,"6"]}"#, InputKind::Legs),
            Err(Rejection::NotANumber)
        );
    }

    #[test]
    fn every_reason_sits_at_its_index_under_a_name_of_its_own() {
        for (k, reason) in Rejection::ALL.iter().enumerate() {
            assert_eq!(reason.index(), k, "{reason}");
            for other in &Rejection::ALL[k + 1..] {
                assert_ne!(reason.name(), other.name());
            }
        }
        assert_eq!(Rejection::OutOfRange.to_string(), "out of range");
    }
}
