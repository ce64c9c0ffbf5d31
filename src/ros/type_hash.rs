//! RIHS01 type hashes (REP-2011) computed from the `.msg` texts of [`super::schema`], the way
//! Jazzy's `rosidl_generator_type_description` computes them: SHA-256 over the compact JSON of
//! the type description (the type's fields, then every type it references, sorted by name;
//! field default values and constants left out), with Python's `json.dumps` separators
//! `", "` and `": "`. Test-only: it checks the hashes that `schema.rs` hard-codes.

use std::collections::BTreeMap;

use super::schema::MsgType;

/// `RIHS01_<sha256 hex>` of `ty`, its dependencies resolved through `deps`.
pub fn rihs01(ty: &MsgType) -> String {
    let mut refs = BTreeMap::new();
    collect(ty, &mut refs);
    let referenced: Vec<String> = refs.values().map(|t| individual(t)).collect();
    let json = format!(
        "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
        individual(ty),
        referenced.join(", ")
    );
    let hex: String = sha256(json.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    format!("RIHS01_{hex}")
}

/// One field of a `.msg`: its name, type id, capacity, string capacity and nested type name.
struct Field {
    name: String,
    type_id: u8,
    capacity: u64,
    string_capacity: u64,
    nested: String,
}

/// The fields of `ty` (constants and blank or comment lines skipped; default values ignored).
fn fields(ty: &MsgType) -> Vec<Field> {
    let pkg = ty.name.split('/').next().expect("names are pkg/msg/Type");
    let mut out = Vec::new();
    for line in ty.text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let Some((type_str, rest)) = line.split_once(char::is_whitespace) else {
            continue; // blank
        };
        let rest = rest.trim_start();
        let name_end = rest
            .find(|c: char| c.is_whitespace() || c == '=')
            .unwrap_or(rest.len());
        let (name, after) = rest.split_at(name_end);
        if after.trim_start().starts_with('=') {
            continue; // a constant
        }
        out.push(field(pkg, type_str, name));
    }
    if out.is_empty() {
        // rosidl gives an empty message one placeholder member.
        out.push(field(pkg, "uint8", "structure_needs_at_least_one_member"));
    }
    out
}

/// Type ids of `type_description_interfaces/msg/FieldType`; arrays add 48, bounded sequences 96
/// and unbounded sequences 144 to the element's id.
fn field(pkg: &str, type_str: &str, name: &str) -> Field {
    let (base, offset, capacity) = match type_str.split_once('[') {
        None => (type_str, 0, 0),
        Some((base, bound)) => {
            let bound = bound.strip_suffix(']').expect("a closing ]");
            match bound.strip_prefix("<=") {
                Some(n) => (base, 96, n.parse().expect("a sequence bound")),
                None if bound.is_empty() => (base, 144, 0),
                None => (base, 48, bound.parse().expect("an array size")),
            }
        }
    };
    let mut string_capacity = 0;
    let mut nested = String::new();
    let id = match base {
        "bool" => 15,
        "byte" => 16,
        "char" | "uint8" => 3, // rosidl_adapter maps char to uint8
        "int8" => 2,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "string" => 17,
        "wstring" => 18,
        _ if base.starts_with("string<=") || base.starts_with("wstring<=") => {
            let (kind, n) = base.split_once("<=").expect("checked");
            string_capacity = n.parse().expect("a string bound");
            if kind == "string" {
                21
            } else {
                22
            }
        }
        _ => {
            nested = match base.split_once('/') {
                Some((p, t)) => format!("{p}/msg/{t}"),
                None => format!("{pkg}/msg/{base}"),
            };
            1
        }
    };
    Field {
        name: name.to_string(),
        type_id: id + offset,
        capacity,
        string_capacity,
        nested,
    }
}

/// Every type `ty` references, directly or not, by name.
fn collect<'a>(ty: &'a MsgType, refs: &mut BTreeMap<&'a str, &'a MsgType>) {
    for f in fields(ty) {
        if f.nested.is_empty() {
            continue;
        }
        let dep = ty
            .deps
            .iter()
            .find(|d| d.name == f.nested)
            .unwrap_or_else(|| panic!("{}: {} is not among its deps", ty.name, f.nested));
        if refs.insert(dep.name, dep).is_none() {
            collect(dep, refs);
        }
    }
}

/// The `IndividualTypeDescription` of `ty` as JSON.
fn individual(ty: &MsgType) -> String {
    let fields: Vec<String> = fields(ty)
        .iter()
        .map(|f| {
            format!(
                "{{\"name\": \"{}\", \"type\": {{\"type_id\": {}, \"capacity\": {}, \
                 \"string_capacity\": {}, \"nested_type_name\": \"{}\"}}}}",
                f.name, f.type_id, f.capacity, f.string_capacity, f.nested
            )
        })
        .collect();
    format!(
        "{{\"type_name\": \"{}\", \"fields\": [{}]}}",
        ty.name,
        fields.join(", ")
    )
}

/// SHA-256 (the `sha2` crate, a dev-dependency: this module is test-only).
fn sha256(data: &[u8]) -> [u8; 32] {
    use sha2::Digest;
    sha2::Sha256::digest(data).into()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::schema::*;

    /// Every type quadsim records (and the dependencies that carry a hash), with the hash
    /// hard-coded in `schema.rs`.
    const HASHED: [&MsgType; 18] = [
        &INPUT_EVENT,
        &STRING,
        &MARKER,
        &MARKER_ARRAY,
        &PARAMETER_EVENT,
        &PARAMETER,
        &PARAMETER_VALUE,
        &POSE_STAMPED,
        &TWIST_STAMPED,
        &ODOMETRY,
        &IMU,
        &TF_MESSAGE,
        &CLOCK,
        &DIAGNOSTIC_ARRAY,
        &COMMAND,
        &HEADER,
        &TIME,
        &TRANSFORM_STAMPED,
    ];

    #[test]
    fn the_published_jazzy_hashes_come_out() {
        // Published by the Jazzy wheels (share/<pkg>/msg/<T>.json), independent of schema.rs.
        for (ty, want) in [
            (
                &TIME,
                "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
            ),
            (
                &HEADER,
                "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
            ),
            (
                &POSE_STAMPED,
                "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
            ),
            (
                &IMU,
                "RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b",
            ),
            (
                &ODOMETRY,
                "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
            ),
            (
                &PARAMETER_EVENT,
                "RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204",
            ),
        ] {
            assert_eq!(rihs01(ty), want, "{}", ty.name);
        }
    }

    #[test]
    fn every_recorded_type_carries_its_computed_hash() {
        for ty in HASHED {
            assert!(
                !ty.hash.is_empty(),
                "{}: no hash, computed {}",
                ty.name,
                rihs01(ty)
            );
            assert_eq!(rihs01(ty), ty.hash, "{}", ty.name);
        }
    }

    #[test]
    fn command_hash_is_the_one_rosidl_computes_from_msg() {
        // rosidl (Jazzy) gives RIHS01_cbd615bf61118ec5… for msg/msg/Command.msg; the whole value
        // from the Jazzy wheels' rosidl_adapter + rosidl_generator_type_description.
        assert!(rihs01(&COMMAND).starts_with("RIHS01_cbd615bf61118ec5"));
        assert_eq!(
            rihs01(&COMMAND),
            "RIHS01_cbd615bf61118ec517c59c9d6c7ffd960315240e63073227d31f1839bb8c81fc"
        );
    }

    #[test]
    fn constants_defaults_comments_and_bounds_are_handled() {
        const T: MsgType = MsgType {
            name: "p/msg/T",
            text: "# c\nuint8 A=1\nbyte B = 2\nfloat64 x 0.5 # d\nchar[16] g\nstring<=5[<=3] s\n\
                   int32[] v\nOther o\n",
            deps: &[&O],
            hash: "",
        };
        const O: MsgType = MsgType {
            name: "p/msg/Other",
            text: "",
            deps: &[],
            hash: "",
        };
        let f = fields(&T);
        let got: Vec<_> = f
            .iter()
            .map(|f| {
                (
                    f.name.as_str(),
                    f.type_id,
                    f.capacity,
                    f.string_capacity,
                    f.nested.as_str(),
                )
            })
            .collect();
        assert_eq!(
            got,
            [
                ("x", 11, 0, 0, ""),
                ("g", 51, 16, 0, ""),
                ("s", 117, 3, 5, ""),
                ("v", 150, 0, 0, ""),
                ("o", 1, 0, 0, "p/msg/Other"),
            ]
        );
        assert_eq!(fields(&O)[0].name, "structure_needs_at_least_one_member");
    }
}
