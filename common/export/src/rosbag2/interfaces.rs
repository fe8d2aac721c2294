//! The ROS 2 message types of a bag, from their `.msg` files: the
//! standard ones the bag uses (`msg/`, their fields as in Jazzy's
//! `common_interfaces` and `rcl_interfaces`, comments left out) and the
//! project's own package (`ros2/flexjoint_msgs/msg/`, the very files a ROS
//! 2 workspace builds). From the text of each come the two things a bag
//! says of a type: its schema (the `ros2msg` encoding: the type's text,
//! then each type it uses, as rosbag2 writes it) and its REP 2011 type
//! hash (`RIHS01_…`, which Jazzy's rosbag2 keeps per topic).

use sha2::{Digest, Sha256};

/// A message type by its full name and `.msg` text.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MsgType {
    /// `package/msg/Name`.
    pub name: &'static str,
    pub text: &'static str,
}

pub const TIME: MsgType = MsgType {
    name: "builtin_interfaces/msg/Time",
    text: include_str!("msg/builtin_interfaces_Time.msg"),
};
pub const HEADER: MsgType = MsgType {
    name: "std_msgs/msg/Header",
    text: include_str!("msg/std_msgs_Header.msg"),
};
pub const FLOAT64: MsgType = MsgType {
    name: "std_msgs/msg/Float64",
    text: include_str!("msg/std_msgs_Float64.msg"),
};
pub const JOINT_STATE: MsgType = MsgType {
    name: "sensor_msgs/msg/JointState",
    text: include_str!("msg/sensor_msgs_JointState.msg"),
};
pub const CYCLE: MsgType = MsgType {
    name: "flexjoint_msgs/msg/Cycle",
    text: include_str!("../../../../ros2/flexjoint_msgs/msg/Cycle.msg"),
};
pub const INCIDENT: MsgType = MsgType {
    name: "flexjoint_msgs/msg/Incident",
    text: include_str!("../../../../ros2/flexjoint_msgs/msg/Incident.msg"),
};
pub const OBSERVER_CONTROLLER: MsgType = MsgType {
    name: "flexjoint_msgs/msg/ObserverController",
    text: include_str!("../../../../ros2/flexjoint_msgs/msg/ObserverController.msg"),
};

/// Every type a bag of this project names.
pub const ALL: [MsgType; 7] = [
    TIME,
    HEADER,
    FLOAT64,
    JOINT_STATE,
    CYCLE,
    INCIDENT,
    OBSERVER_CONTROLLER,
];

/// One field of a `.msg`: its name, its type as written, and that type resolved.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    pub name: String,
    /// As written in the file (`std_msgs/Header`, `float64[4]`): the
    /// schema's `MSG:` lines name a type so.
    pub written: String,
    pub kind: FieldKind,
}

/// A field's type as REP 2011 describes it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldKind {
    /// The base type's id (`type_description_interfaces/msg/FieldType`),
    /// plus 48 for an array, 96 for a bounded and 144 for an unbounded sequence.
    pub type_id: u8,
    pub capacity: u64,
    pub string_capacity: u64,
    /// A nested type's full name, else empty.
    pub nested: String,
}

/// Why a `.msg` text was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MsgError {
    #[error("{ty}: line {line}: `{text}` is not `<type> <name>`")]
    Line {
        ty: String,
        line: usize,
        text: String,
    },
    #[error("{ty}: field {field}: type `{written}` is not known")]
    UnknownType {
        ty: String,
        field: String,
        written: String,
    },
}

/// The fields of `ty`, in the order of its file; constants are left out
/// (REP 2011 does not hash them, and CDR does not carry them).
pub fn fields(ty: &MsgType) -> Result<Vec<Field>, MsgError> {
    let package = ty.name.split('/').next().unwrap_or_default();
    let mut out = Vec::new();
    for (i, raw) in ty.text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or_default().trim();
        if line.is_empty() {
            continue;
        }
        let mut words = line.split_whitespace();
        let (Some(written), Some(name)) = (words.next(), words.next()) else {
            return Err(MsgError::Line {
                ty: ty.name.into(),
                line: i + 1,
                text: raw.into(),
            });
        };
        if line.contains('=') && !written.contains("<=") || name.contains('=') {
            continue; // a constant
        }
        let kind = kind_of(written, package).ok_or_else(|| MsgError::UnknownType {
            ty: ty.name.into(),
            field: name.into(),
            written: written.into(),
        })?;
        out.push(Field {
            name: name.into(),
            written: written.into(),
            kind,
        });
    }
    Ok(out)
}

/// `float64[]`, `string<=8`, `std_msgs/Header`, `Cycle[<=4]` as REP 2011 ids.
fn kind_of(written: &str, package: &str) -> Option<FieldKind> {
    let (base, array) = match written.find('[') {
        Some(at) => (&written[..at], Some(written[at + 1..].strip_suffix(']')?)),
        None => (written, None),
    };
    let (step, capacity) = match array {
        None => (0, 0),
        Some("") => (144, 0),
        Some(n) => match n.strip_prefix("<=") {
            Some(max) => (96, max.parse().ok()?),
            None => (48, n.parse().ok()?),
        },
    };
    let (id, string_capacity, nested) = match base.split_once("<=") {
        Some(("string", n)) => (21, n.parse().ok()?, String::new()),
        Some(("wstring", n)) => (22, n.parse().ok()?, String::new()),
        Some(_) => return None,
        None => match primitive(base) {
            Some(id) => (id, 0, String::new()),
            None => (1, 0, full_name(base, package)?),
        },
    };
    Some(FieldKind {
        type_id: id + step,
        capacity,
        string_capacity,
        nested,
    })
}

/// `type_description_interfaces/msg/FieldType`'s ids of the `.msg`
/// primitives (`char` is `uint8` and `byte` an octet in ROS 2's mapping).
fn primitive(base: &str) -> Option<u8> {
    Some(match base {
        "int8" => 2,
        "uint8" | "char" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        "string" => 17,
        "wstring" => 18,
        _ => return None,
    })
}

/// `pkg/Name` → `pkg/msg/Name`; a bare `Name` is of the field's own package.
fn full_name(base: &str, package: &str) -> Option<String> {
    let ok = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    match base.split_once('/') {
        Some((pkg, name)) if ok(pkg) && ok(name) => Some(format!("{pkg}/msg/{name}")),
        None if ok(base) => Some(format!("{package}/msg/{base}")),
        _ => None,
    }
}

/// The type of `name` among [`ALL`].
pub fn by_name(name: &str) -> Option<&'static MsgType> {
    ALL.iter().find(|t| t.name == name)
}

/// Why a type's schema or hash could not be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TypeError {
    #[error(transparent)]
    Msg(#[from] MsgError),
    #[error("{ty} uses {missing}, which is not among the bag's types")]
    Missing { ty: String, missing: String },
}

/// `ty` and every type it uses, transitively: (full name, as written
/// where first used), depth first with each type's own in sorted order
/// and each once, as rosbag2's `LocalMessageDefinitionSource` orders them.
fn dependencies(ty: &MsgType) -> Result<Vec<(&'static MsgType, String)>, TypeError> {
    fn walk(ty: &MsgType, seen: &mut Vec<(&'static MsgType, String)>) -> Result<(), TypeError> {
        let mut own: Vec<(String, String)> = fields(ty)?
            .into_iter()
            .filter(|f| !f.kind.nested.is_empty())
            .map(|f| {
                let written = f.written.split('[').next().unwrap_or_default();
                let written = if written.contains('/') {
                    written.to_string()
                } else {
                    format!(
                        "{}/{written}",
                        ty.name.split('/').next().unwrap_or_default()
                    )
                };
                (written, f.kind.nested)
            })
            .collect();
        own.sort();
        own.dedup();
        for (written, full) in own {
            let dep = by_name(&full).ok_or_else(|| TypeError::Missing {
                ty: ty.name.into(),
                missing: full.clone(),
            })?;
            if seen.iter().any(|(t, _)| t.name == dep.name) {
                continue;
            }
            seen.push((dep, written));
            walk(dep, seen)?;
        }
        Ok(())
    }
    let mut seen = Vec::new();
    walk(ty, &mut seen)?;
    Ok(seen)
}

/// The schema of `ty` in the `ros2msg` encoding: its text, then for each
/// type it uses a line of 80 `=`, `MSG: <name as written>` and that text.
pub fn schema(ty: &MsgType) -> Result<String, TypeError> {
    let mut out = ty.text.to_string();
    for (dep, written) in dependencies(ty)? {
        out.push('\n');
        out.push_str(&"=".repeat(80));
        out.push_str("\nMSG: ");
        out.push_str(&written);
        out.push('\n');
        out.push_str(dep.text);
    }
    Ok(out)
}

/// REP 2011's hash of `ty`: `RIHS01_` and the SHA-256 of its type
/// description (its fields and those of every type it uses, sorted by
/// name) as the JSON rosidl hashes, with `", "` and `": "` between items.
pub fn type_hash(ty: &MsgType) -> Result<String, TypeError> {
    let mut refs: Vec<&MsgType> = dependencies(ty)?.into_iter().map(|(t, _)| t).collect();
    refs.sort_by_key(|t| t.name);
    let mut json = String::from("{\"type_description\": ");
    description(ty, &mut json)?;
    json.push_str(", \"referenced_type_descriptions\": [");
    for (i, r) in refs.iter().enumerate() {
        if i > 0 {
            json.push_str(", ");
        }
        description(r, &mut json)?;
    }
    json.push_str("]}");
    let digest = Sha256::digest(json.as_bytes());
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    Ok(format!("RIHS01_{hex}"))
}

/// `{"type_name": …, "fields": [{"name": …, "type": {…}}, …]}`. Names are
/// ASCII letters, digits, `_` and `/` (checked by [`fields`]): nothing to escape.
fn description(ty: &MsgType, json: &mut String) -> Result<(), TypeError> {
    use std::fmt::Write;
    let _ = write!(json, "{{\"type_name\": \"{}\", \"fields\": [", ty.name);
    for (i, f) in fields(ty)?.iter().enumerate() {
        if i > 0 {
            json.push_str(", ");
        }
        let k = &f.kind;
        let _ = write!(
            json,
            "{{\"name\": \"{}\", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": \"{}\"}}}}",
            f.name, k.type_id, k.capacity, k.string_capacity, k.nested
        );
    }
    json.push_str("]}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hashes ROS 2 Jazzy gives the standard types (`ros2 topic info
    /// --verbose` prints them; the same in rosbag2's bags of Jazzy): a
    /// slip in the JSON, an id or the order of the references changes them.
    #[test]
    fn the_standard_types_hash_as_in_ros_2_jazzy() {
        for (ty, want) in [
            (
                TIME,
                "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
            ),
            (
                HEADER,
                "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
            ),
            (
                FLOAT64,
                "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
            ),
            (
                JOINT_STATE,
                "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
            ),
        ] {
            assert_eq!(type_hash(&ty).unwrap(), want, "{}", ty.name);
        }
    }

    #[test]
    fn a_schema_holds_each_type_it_uses_once_depth_first() {
        let s = schema(&JOINT_STATE).unwrap();
        let names: Vec<&str> = s.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
        assert_eq!(names, ["std_msgs/Header", "builtin_interfaces/Time"]);
        assert!(s.starts_with(JOINT_STATE.text));
        assert!(s.contains(&format!("\n\n{}\nMSG: std_msgs/Header\n", "=".repeat(80))));
        for ty in ALL {
            schema(&ty).unwrap();
        }
    }

    #[test]
    fn fields_resolve_arrays_bounds_and_packages_and_refuse_what_is_not_a_type() {
        let ty = MsgType {
            name: "p/msg/T",
            text: "# c\nfloat64[4] a  # x\nstring<=8[<=3] b\nOther[] c\nint32 K=3\nuint8 d 7\n",
        };
        let f = fields(&ty).unwrap();
        let k: Vec<_> = f
            .iter()
            .map(|f| {
                (
                    f.name.as_str(),
                    f.kind.type_id,
                    f.kind.capacity,
                    f.kind.string_capacity,
                )
            })
            .collect();
        assert_eq!(
            k,
            [
                ("a", 59, 4, 0),
                ("b", 117, 3, 8),
                ("c", 145, 0, 0),
                ("d", 3, 0, 0)
            ]
        );
        assert_eq!(f[2].kind.nested, "p/msg/Other");
        let bad = MsgType {
            name: "p/msg/T",
            text: "float64[x] y\n",
        };
        assert_eq!(
            fields(&bad).unwrap_err().to_string(),
            "p/msg/T: field y: type `float64[x]` is not known"
        );
        // A misspelt primitive is a type of the package, which the bag lacks.
        let missing = MsgType {
            name: "p/msg/T",
            text: "flaot64 x\n",
        };
        assert_eq!(
            schema(&missing).unwrap_err().to_string(),
            "p/msg/T uses p/msg/flaot64, which is not among the bag's types"
        );
    }
}
