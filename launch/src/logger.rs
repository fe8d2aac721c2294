//! A launch with a logger: logger-proc starts first, and the loop only once
//! iceoryx2 itself shows the logger's subscribers on the loop's four
//! services; otherwise its first cycles would not be recorded.

use std::path::Path;
use std::time::{Duration, Instant};

use common::channel::{self, Ipc, Kind, PubSubFactory, ServiceNames};
use common::msg::{PlantState, SensorSample, Telemetry, TorqueSample};
use common::report;
use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::prelude::*;

use crate::peers::{describe, spawn, Peer};
use crate::{LaunchError, LoggerProblem};

/// How long logger-proc has to subscribe.
const LOGGER_READY_WITHIN: Duration = Duration::from_secs(10);

/// The loop's four services as the loop opens them (same payloads, same
/// QoS), held by a node of the launcher's own while it looks at them.
struct Services {
    sensor: PubSubFactory<Ipc, SensorSample, ()>,
    torque: PubSubFactory<Ipc, TorqueSample, ()>,
    plant_state: PubSubFactory<Ipc, PlantState, ()>,
    telemetry: PubSubFactory<Ipc, Telemetry, ()>,
    _node: Node<Ipc>,
}

impl Services {
    fn open(prefix: &str) -> Result<Self, LaunchError> {
        let names = ServiceNames::new(prefix)?;
        let node = channel::node("bench-pair")?;
        Ok(Self {
            sensor: channel::pubsub(&node, &names.sensor, Kind::Loop)?,
            torque: channel::pubsub(&node, &names.torque, Kind::Loop)?,
            plant_state: channel::pubsub(&node, &names.plant_state, Kind::Observation)?,
            telemetry: channel::pubsub(&node, &names.telemetry, Kind::Observation)?,
            _node: node,
        })
    }

    /// Each of the four lists a subscriber of `node`.
    fn all_subscribed_by(&self, node: &UniqueNodeId) -> bool {
        subscribed(&self.sensor, node)
            && subscribed(&self.torque, node)
            && subscribed(&self.plant_state, node)
            && subscribed(&self.telemetry, node)
    }
}

fn subscribed<T: std::fmt::Debug + ZeroCopySend>(
    service: &PubSubFactory<Ipc, T, ()>,
    node: &UniqueNodeId,
) -> bool {
    let mut found = false;
    service.dynamic_config().list_subscribers(|s| {
        found = s.node_id == *node;
        if found {
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    found
}

/// The node of the live process `pid`, once it has created one.
fn node_of(pid: u32) -> Result<Option<UniqueNodeId>, LaunchError> {
    let mut id = None;
    Node::<Ipc>::list(channel::config(), |n| {
        if let NodeState::Alive(view) = &n {
            if view
                .details()
                .as_ref()
                .is_some_and(|d| d.process_id().value() == pid as i32)
            {
                id = Some(*view.id());
                return CallbackProgression::Stop;
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| LaunchError::ListNodes {
        root: channel::config().global.root_path().to_string(),
        why: format!("{e:?}"),
    })?;
    Ok(id)
}

/// Starts logger-proc on `prefix`, recording to `<out>/logger.csv`, and
/// returns once it is subscribed to every service. Before the loop, so
/// polling every 5 ms disturbs nothing.
pub fn start_logger(bin: &Path, prefix: &str, out: &Path) -> Result<Peer, LaunchError> {
    // Opened before the logger starts: the two never race to create them.
    let services = Services::open(prefix)?;
    let args = [
        "--prefix".to_string(),
        prefix.to_string(),
        "--out".into(),
        out.join(report::LOGGER_CSV).display().to_string(),
        "--wait-for-loop".into(),
        "30".into(),
    ];
    let mut logger = spawn("logger-proc", bin, &args, out, report::LOGGER_LOG)?;
    let started = Instant::now();
    loop {
        if let Some(node) = node_of(logger.child.id())? {
            if services.all_subscribed_by(&node) {
                return Ok(logger);
            }
        }
        if let Ok(Some(st)) = logger.child.try_wait() {
            // Its last words reach the pipe before its end.
            logger.join_reader();
            return Err(LaunchError::Logger {
                how: LoggerProblem::Ended(describe(&st)),
                stderr: logger.stderr().trim().to_string(),
            });
        }
        if started.elapsed() > LOGGER_READY_WITHIN {
            let _ = logger.child.kill();
            return Err(LaunchError::Logger {
                how: LoggerProblem::NotSubscribed(LOGGER_READY_WITHIN.as_secs()),
                stderr: logger.stderr().trim().to_string(),
            });
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}
