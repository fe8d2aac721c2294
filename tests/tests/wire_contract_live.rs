//! docs/wire-contract.md's services and QoS against what a running loop
//! actually opened: a plant-proc and a controller-proc (`--wait event`, so
//! that the event services exist too) run on a prefix of their own, and
//! every service the doc lists is looked up with iceoryx2's own API
//! (`Service::details`): its static config must hold each QoS value of the
//! doc's tables, its payload type name, size and alignment and its user
//! header must be the doc's, and the processes the doc names must hold it;
//! a service under the prefix that `Service::list` shows and the doc lacks
//! fails too.
//! The payload layouts against the Rust types: common/tests/wire_contract.rs.

use std::collections::BTreeMap;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::channel::{self, Ipc};
use common::msg::{SensorSample, TorqueSample};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use iceoryx2::service::static_config::StaticConfig;
use integration_tests::{answered_at_or_after, bin, signal, wait_for_plant_state};

const DOC: &str = "docs/wire-contract.md";

fn doc() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/wire-contract.md");
    std::fs::read_to_string(path).expect("docs/wire-contract.md exists")
}

/// The lines under the heading that contains `heading`, up to the next one.
fn section<'a>(doc: &'a str, heading: &str) -> Vec<&'a str> {
    let start = doc
        .lines()
        .position(|l| l.starts_with('#') && l.contains(heading))
        .unwrap_or_else(|| panic!("no heading with {heading} in {DOC}"));
    doc.lines()
        .skip(start + 1)
        .take_while(|l| !l.starts_with('#'))
        .collect()
}

/// The prose under `heading` as one line, every run of whitespace one space
/// (sentences wrap across lines and list indents).
fn prose(doc: &str, heading: &str) -> String {
    section(doc, heading)
        .join(" ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// The first table under `heading`: its header row and its other rows,
/// cells trimmed of spaces and backticks.
fn table(doc: &str, heading: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut rows = section(doc, heading)
        .into_iter()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .filter(|l| !l.starts_with("|---"))
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().trim_matches('`').to_string())
                .collect::<Vec<_>>()
        });
    let header = rows
        .next()
        .unwrap_or_else(|| panic!("no table under {heading} in {DOC}"));
    (header, rows.collect())
}

/// The `key(value)` settings written in backticks after `lead` in the
/// `heading` section's prose, up to the end of that sentence.
fn prose_settings(doc: &str, heading: &str, lead: &str) -> BTreeMap<String, String> {
    let text = prose(doc, heading);
    let at = text
        .find(lead)
        .unwrap_or_else(|| panic!("{DOC}, {heading}: no '{lead}'"));
    let sentence = text[at + lead.len()..].split(". ").next().unwrap();
    let settings: BTreeMap<String, String> = sentence
        .split('`')
        .skip(1)
        .step_by(2)
        .filter_map(|s| {
            let (key, rest) = s.split_once('(')?;
            Some((key.to_string(), rest.strip_suffix(')')?.to_string()))
        })
        .collect();
    assert!(
        !settings.is_empty(),
        "{DOC}, {heading}: no `setting(value)` after '{lead}'"
    );
    settings
}

/// "Size N, alignment A." under the payload's own heading, or why not.
fn documented_alignment(doc: &str, type_name: &str) -> String {
    let heading = format!("`{type_name}`");
    if !doc
        .lines()
        .any(|l| l.starts_with('#') && l.contains(&heading))
    {
        return format!("no heading {heading}");
    }
    section(doc, &heading)
        .into_iter()
        .find(|l| l.starts_with("Size "))
        .and_then(|l| l.split("alignment ").nth(1)?.strip_suffix('.'))
        .map_or(
            format!("no 'Size N, alignment A.' under {heading}"),
            str::to_string,
        )
}

/// A plant and a controller on a prefix of their own; both stopped and
/// reaped however the test ends.
struct Loop {
    prefix: String,
    plant: Child,
    controller: Child,
    out: tempfile::TempDir,
}

impl Loop {
    /// Starts the loop at a low rate with event waits, and returns once it
    /// answers cycles.
    fn start() -> Self {
        let prefix = format!("test-wire-live-{}", std::process::id());
        let out = tempfile::tempdir().unwrap();
        let spawn = |exe: &str, extra: &[&str]| {
            let dir = out.path().join(exe);
            std::fs::create_dir_all(&dir).unwrap();
            Command::new(bin(exe))
                .args(["--prefix", &prefix, "--wait", "event", "--rate", "200"])
                .args(["--core", "none", "--out"])
                .arg(&dir)
                .args(extra)
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(dir.join("stderr")).unwrap())
                .spawn()
                .unwrap()
        };
        let controller = spawn("controller-proc", &[]);
        // Long enough to be stopped by the test, never by its own end.
        let plant = spawn("plant-proc", &["--duration", "600", "--blackbox-s", "0"]);
        let running = Self {
            prefix,
            plant,
            controller,
            out,
        };
        wait_for_plant_state(
            &running.prefix,
            "answered cycle",
            Duration::from_secs(30),
            answered_at_or_after(1),
        );
        running
    }

    /// The process ids the doc's "the plant" and "the controller" stand for.
    fn pid_of(&self, role: &str) -> Option<u32> {
        match role {
            "the plant" => Some(self.plant.id()),
            "the controller" => Some(self.controller.id()),
            _ => None,
        }
    }
}

impl Drop for Loop {
    fn drop(&mut self) {
        if std::thread::panicking() {
            for exe in ["plant-proc", "controller-proc"] {
                let log = std::fs::read_to_string(self.out.path().join(exe).join("stderr"));
                eprintln!("{exe}'s stderr:\n{}", log.unwrap_or_default());
            }
        }
        for child in [&mut self.plant, &mut self.controller] {
            if child.try_wait().ok().flatten().is_some() {
                continue;
            }
            signal(child, libc::SIGTERM);
            let give_up = Instant::now() + Duration::from_secs(10);
            while child.try_wait().ok().flatten().is_none() {
                if Instant::now() > give_up {
                    let _ = child.kill();
                    let _ = child.wait();
                    break;
                }
                // Polls the child's exit, within the 10 s above.
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
}

/// One service of the doc's Services table, as the running loop holds it.
struct Found {
    name: String,
    /// The doc's name with `<prefix>` left in, as the QoS tables name it.
    suffix: String,
    config: StaticConfig,
}

/// Looks up `name` with iceoryx2's API; fails naming it if it is absent.
fn find(name: &str, pattern: &str) -> (StaticConfig, Vec<u32>) {
    let messaging = match pattern {
        "publish-subscribe" => MessagingPattern::PublishSubscribe,
        "event" => MessagingPattern::Event,
        other => panic!("{DOC}, Services: '{name}' has pattern '{other}', not one this test reads"),
    };
    let service = ServiceName::new(name).unwrap_or_else(|e| panic!("{name}: {e:?}"));
    let details = <Ipc as Service>::details(&service, channel::config(), messaging)
        .unwrap_or_else(|e| panic!("{name}: iceoryx2 cannot read its details: {e:?}"))
        .unwrap_or_else(|| panic!("the running loop has no {pattern} service '{name}'"));
    let live_pids = details
        .dynamic_details
        .map(|d| d.nodes)
        .unwrap_or_default()
        .iter()
        .filter_map(|n| match n {
            NodeState::Alive(view) => view.details().as_ref(),
            _ => None,
        })
        .map(|d| d.process_id().value() as u32)
        .collect();
    (details.static_details, live_pids)
}

/// Every service of the doc's Services table, held by the processes the
/// table names as its publisher.
fn services_of(running: &Loop, doc: &str) -> Vec<Found> {
    let (_, rows) = table(doc, "## Services");
    rows.iter()
        .map(|row| {
            let name = row[0].replace("<prefix>", &running.prefix);
            let (config, live_pids) = find(&name, &row[1]);
            let publisher = running.pid_of(&row[2]).unwrap_or_else(|| {
                panic!("{DOC}, Services: '{}' is no process of this loop", row[2])
            });
            // Loggers are not part of this loop: only the processes it has.
            let subscribers = row[3]
                .split(", ")
                .filter_map(|r| Some((r, running.pid_of(r)?)));
            for (role, pid) in std::iter::once((row[2].as_str(), publisher)).chain(subscribers) {
                assert!(
                    live_pids.contains(&pid),
                    "'{name}': {role} (pid {pid}) is not among its live nodes {live_pids:?}"
                );
            }
            Found {
                suffix: row[0].trim_start_matches("<prefix>/").to_string(),
                name,
                config,
            }
        })
        .collect()
}

/// Every service under the loop's prefix that iceoryx2 lists and the doc's
/// Services table does not.
fn undocumented_services(running: &Loop, documented: &[Found]) -> Vec<String> {
    let mut names = Vec::new();
    <Ipc as Service>::list(channel::config(), |s| {
        names.push(s.static_details.name().to_string());
        CallbackProgression::Continue
    })
    .unwrap_or_else(|e| panic!("iceoryx2 cannot list the services: {e:?}"));
    let ours = format!("{}/", running.prefix);
    names
        .into_iter()
        .filter(|n| n.starts_with(&ours) && !documented.iter().any(|d| &d.name == n))
        .map(|n| format!("'{n}': the running loop opened it, the doc's Services table lacks it"))
        .collect()
}

/// The settings of the doc's QoS table, as a publish-subscribe service holds them.
fn pubsub_settings(config: &StaticConfig) -> BTreeMap<&'static str, String> {
    let c = config.publish_subscribe();
    BTreeMap::from([
        ("max_publishers", c.max_publishers().to_string()),
        ("max_subscribers", c.max_subscribers().to_string()),
        ("max_nodes", c.max_nodes().to_string()),
        ("history_size", c.history_size().to_string()),
        (
            "subscriber_max_buffer_size",
            c.subscriber_max_buffer_size().to_string(),
        ),
        (
            "subscriber_max_borrowed_samples",
            c.subscriber_max_borrowed_samples().to_string(),
        ),
        ("enable_safe_overflow", c.has_safe_overflow().to_string()),
    ])
}

fn event_settings(config: &StaticConfig) -> BTreeMap<&'static str, String> {
    let c = config.event();
    BTreeMap::from([
        ("max_notifiers", c.max_notifiers().to_string()),
        ("max_listeners", c.max_listeners().to_string()),
        ("max_nodes", c.max_nodes().to_string()),
    ])
}

/// Each (setting, documented value) against what `service` holds: what
/// differs, and what either side has that the other lacks.
fn compare(
    service: &str,
    documented: &BTreeMap<String, String>,
    held: &BTreeMap<&'static str, String>,
    problems: &mut Vec<String>,
) {
    for (key, want) in documented {
        match held.get(key.as_str()) {
            None => problems.push(format!(
                "'{service}': the doc's {key} is no setting of its static config this test reads"
            )),
            Some(got) if got != want => problems.push(format!(
                "'{service}': {key} is {got} in the running service, {want} in the doc"
            )),
            Some(_) => {}
        }
    }
    for key in held.keys().filter(|k| !documented.contains_key(**k)) {
        problems.push(format!("'{service}': the doc gives no {key}"));
    }
}

/// The QoS table's values for one service: the column whose header names it.
fn documented_pubsub_qos(doc: &str, suffix: &str) -> Option<BTreeMap<String, String>> {
    let (header, rows) = table(doc, "## QoS");
    let column = header
        .iter()
        .position(|h| h.split(',').any(|s| s.trim() == suffix))?;
    Some(
        rows.iter()
            .map(|r| (r[0].clone(), r[column].clone()))
            .collect(),
    )
}

fn check_payload(doc: &str, service: &Found, row: &[String], problems: &mut Vec<String>) {
    let details = service.config.publish_subscribe().message_type_details();
    let payload = &details.payload;
    let held = (
        payload.type_name().to_string(),
        payload.size().to_string(),
        payload.alignment().to_string(),
    );
    let documented = (
        row[4].clone(),
        row[5].clone(),
        documented_alignment(doc, &row[4]),
    );
    if held != documented {
        problems.push(format!(
            "'{}': payload (type name, size, alignment) is {held:?} in the running service, {documented:?} in the doc",
            service.name
        ));
    }
    let header = &details.user_header;
    let said = format!(
        "(type name `{}`, size {}, alignment {})",
        header.type_name(),
        header.size(),
        header.alignment()
    );
    if !prose(doc, "## Transport").contains(&said) {
        problems.push(format!(
            "'{}': its user header is {said}, which the doc's Transport section does not say",
            service.name
        ));
    }
}

/// The loop's own subscribers on sensor and torque hold the buffer the doc
/// gives them ("the loop's own subscribers use `buffer_size(N)`").
fn check_loop_buffers(running: &Loop, doc: &str, problems: &mut Vec<String>) {
    let want = prose_settings(doc, "## QoS", "the loop's own subscribers use")
        .remove("buffer_size")
        .expect("the doc gives the loop's subscribers a buffer_size");
    let names = channel::ServiceNames::new(&running.prefix).unwrap();
    let node = channel::node(&format!("test-wire-live-{}", std::process::id())).unwrap();
    let mut held = |name: &ServiceName, sizes: Vec<usize>| {
        if sizes.is_empty() {
            problems.push(format!(
                "'{name}': the running loop has no subscriber on it"
            ));
        }
        for size in sizes.into_iter().filter(|s| s.to_string() != want) {
            problems.push(format!(
                "'{name}': a loop subscriber's buffer_size is {size}, {want} in the doc"
            ));
        }
    };
    macro_rules! buffer_sizes {
        ($name:expr, $t:ty) => {{
            let service = node
                .service_builder($name)
                .publish_subscribe::<$t>()
                .open()
                .unwrap_or_else(|e| panic!("'{}': {e:?}", $name));
            let mut sizes = Vec::new();
            service.dynamic_config().list_subscribers(|s| {
                sizes.push(s.buffer_size);
                CallbackProgression::Continue
            });
            sizes
        }};
    }
    held(&names.sensor, buffer_sizes!(&names.sensor, SensorSample));
    held(&names.torque, buffer_sizes!(&names.torque, TorqueSample));
}

#[test]
fn the_running_services_hold_the_documented_qos_and_types() {
    let _one = integration_tests::one_loop();
    let doc = doc();
    let running = Loop::start();
    let (_, rows) = table(&doc, "## Services");
    let services = services_of(&running, &doc);
    let event_qos = prose_settings(&doc, "## QoS", "Event services:");
    let mut problems = undocumented_services(&running, &services);
    for (service, row) in services.iter().zip(&rows) {
        if row[1] == "event" {
            let held = event_settings(&service.config);
            compare(&service.name, &event_qos, &held, &mut problems);
            continue;
        }
        match documented_pubsub_qos(&doc, &service.suffix) {
            Some(documented) => {
                let held = pubsub_settings(&service.config);
                compare(&service.name, &documented, &held, &mut problems);
            }
            None => problems.push(format!(
                "'{}': no column of the doc's QoS table names {}",
                service.name, service.suffix
            )),
        }
        check_payload(&doc, service, row, &mut problems);
    }
    check_loop_buffers(&running, &doc, &mut problems);
    // The loop still ran while it was read: these were its live services.
    wait_for_plant_state(
        &running.prefix,
        "answered cycle after the services were read",
        Duration::from_secs(30),
        answered_at_or_after(1),
    );
    assert!(
        problems.is_empty(),
        "{DOC} against the running loop's services:\n{}",
        problems.join("\n")
    );
}
