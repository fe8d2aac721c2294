//! docs/wire-contract.md is what a peer in another language builds from, so
//! it must not drift from the Rust types: this test parses its tables and
//! checks every payload field (name, type, offset, size), every payload's
//! size and alignment, the type names, the flag bits and the miss-cause
//! codes. The QoS tables are checked against the services a running loop
//! opened, not against constants: tests/tests/wire_contract_live.rs.

use std::collections::BTreeMap;
use std::mem::{align_of, offset_of, size_of};

use common::channel;
use common::msg::{flags, MissCause, Owner, PlantState, SensorSample, Telemetry, TorqueSample};
use iceoryx2::prelude::ZeroCopySend;

fn doc() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/wire-contract.md");
    std::fs::read_to_string(path).expect("docs/wire-contract.md exists")
}

/// The cells of every table row under the heading that contains `heading`,
/// up to the next heading.
fn table_under(doc: &str, heading: &str) -> Vec<Vec<String>> {
    let start = doc
        .lines()
        .position(|l| l.starts_with('#') && l.contains(heading))
        .unwrap_or_else(|| panic!("no heading with {heading} in docs/wire-contract.md"));
    doc.lines()
        .skip(start + 1)
        .take_while(|l| !l.starts_with('#'))
        .filter(|l| l.starts_with('|') && !l.starts_with("|---"))
        .skip(1) // header row
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().trim_matches('`').to_string())
                .collect()
        })
        .collect()
}

/// (field, type, offset, size) as the compiler lays the struct out.
macro_rules! layout {
    ($t:ty; $($f:ident),+ $(,)?) => {{
        let v = <$t>::default();
        vec![$((
            stringify!($f).to_string(),
            std::any::type_name_of_val(&v.$f).to_string(),
            offset_of!($t, $f),
            std::mem::size_of_val(&v.$f),
        )),+]
    }};
}

fn documented_fields(doc: &str, type_name: &str) -> Vec<(String, String, usize, usize)> {
    table_under(doc, &format!("`{type_name}`"))
        .into_iter()
        .map(|c| {
            assert!(c.len() >= 4, "{type_name}: short row {c:?}");
            let n = |s: &str| {
                s.parse::<usize>()
                    .unwrap_or_else(|_| panic!("{type_name}: '{s}' is not a number"))
            };
            (c[0].clone(), c[1].clone(), n(&c[2]), n(&c[3]))
        })
        .collect()
}

fn size_line(doc: &str, type_name: &str) -> (usize, usize) {
    let heading = format!("`{type_name}`");
    let start = doc
        .lines()
        .position(|l| l.starts_with('#') && l.contains(&heading))
        .unwrap();
    let line = doc
        .lines()
        .skip(start + 1)
        .take_while(|l| !l.starts_with('#'))
        .find(|l| l.starts_with("Size "))
        .unwrap_or_else(|| panic!("{type_name}: no 'Size N, alignment A.' line"));
    let nums: Vec<usize> = line
        .split(|c: char| !c.is_ascii_digit())
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().unwrap())
        .collect();
    (nums[0], nums[1])
}

fn check<T: ZeroCopySend>(doc: &str, actual: Vec<(String, String, usize, usize)>) {
    // SAFETY: type_name only returns the derive's string.
    let name = unsafe { <T as ZeroCopySend>::type_name() };
    assert_eq!(
        documented_fields(doc, name),
        actual,
        "{name}: docs/wire-contract.md (left) differs from the Rust type (right)"
    );
    assert_eq!(
        size_line(doc, name),
        (size_of::<T>(), align_of::<T>()),
        "{name}: size and alignment"
    );
}

#[test]
fn payload_tables_match_the_rust_types() {
    let doc = doc();
    check::<SensorSample>(
        &doc,
        layout!(SensorSample; seq, t_sample_ns, sim_time, y, flags, reserved),
    );
    check::<TorqueSample>(
        &doc,
        layout!(TorqueSample; seq, t_sample_ns, t_recv_ns, t_send_ns, u, flags, reserved),
    );
    check::<PlantState>(
        &doc,
        layout!(PlantState; seq, t_sample_ns, t_torque_ns, sim_time, x, u, flags, miss_run),
    );
    check::<Telemetry>(
        &doc,
        layout!(Telemetry; seq, t_recv_ns, t_send_ns, z_hat, theta, eta, s, yr, u, compute_ns),
    );
    check::<Owner>(&doc, layout!(Owner; pid));
}

#[test]
fn services_table_names_each_type_and_size() {
    let doc = doc();
    let names = channel::ServiceNames::new("P").unwrap();
    let rows: BTreeMap<String, Vec<String>> = table_under(&doc, "## Services")
        .into_iter()
        .map(|c| (c[0].replace("<prefix>", "P"), c))
        .collect();
    // SAFETY: type_name only returns the derive's string.
    let expect = unsafe {
        [
            (
                &names.sensor,
                SensorSample::type_name(),
                size_of::<SensorSample>(),
            ),
            (
                &names.torque,
                TorqueSample::type_name(),
                size_of::<TorqueSample>(),
            ),
            (
                &names.plant_state,
                PlantState::type_name(),
                size_of::<PlantState>(),
            ),
            (
                &names.telemetry,
                Telemetry::type_name(),
                size_of::<Telemetry>(),
            ),
            (&names.owner_plant, Owner::type_name(), size_of::<Owner>()),
            (
                &names.owner_controller,
                Owner::type_name(),
                size_of::<Owner>(),
            ),
        ]
    };
    for (service, type_name, size) in expect {
        let row = rows
            .get(service.as_str())
            .unwrap_or_else(|| panic!("service {service} missing from the table"));
        assert_eq!(row[4], type_name, "{service}");
        assert_eq!(row[5], size.to_string(), "{service}");
    }
    for event in [&names.sensor_event, &names.torque_event] {
        assert_eq!(rows[event.as_str()][1], "event", "{event}");
    }
}

#[test]
fn flag_bits_match() {
    let doc = doc();
    let rows = table_under(&doc, "### Flags");
    let expect = [
        ("END", flags::END),
        ("WARMUP", flags::WARMUP),
        ("MISS", flags::MISS),
        ("SAFE", flags::SAFE),
        ("REJECTED", flags::REJECTED),
        ("SATURATED", flags::SATURATED),
        ("STEAL", flags::STEAL),
    ];
    assert_eq!(rows.len(), expect.len());
    for (row, (name, value)) in rows.iter().zip(expect) {
        assert_eq!(row[2], name);
        assert_eq!(row[1], value.to_string(), "{name}");
        assert_eq!(row[0], value.trailing_zeros().to_string(), "{name}");
    }
}

#[test]
fn miss_cause_codes_match() {
    let doc = doc();
    let rows = table_under(&doc, "### Miss causes");
    let documented: Vec<(String, String)> =
        rows.iter().map(|r| (r[0].clone(), r[1].clone())).collect();
    let actual: Vec<(String, String)> = MissCause::ALL
        .iter()
        .map(|c| ((*c as u32).to_string(), c.name().to_string()))
        .collect();
    assert_eq!(
        documented, actual,
        "docs/wire-contract.md (left) against MissCause (right)"
    );
    // Where the code sits in the flags, as the text gives it to a peer.
    let shift = format!("(flags >> {}) & 0xF", flags::CAUSE_SHIFT);
    let mask = format!("0x{:X}", flags::CAUSE_MASK);
    assert_eq!(flags::CAUSE_MASK, 0xF << flags::CAUSE_SHIFT);
    for text in [shift, mask] {
        assert!(
            doc.contains(&text),
            "docs/wire-contract.md does not say {text}"
        );
    }
}
