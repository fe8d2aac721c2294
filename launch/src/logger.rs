//! A launch with a logger: logger-proc starts first, and the loop only once
//! iceoryx2 itself shows the logger's subscribers on the loop's four
//! services; otherwise its first cycles would not be recorded.

use std::path::Path;
use std::time::{Duration, Instant};

use common::channel::{self, Ipc, Kind, PubSubFactory, ServiceNames};
use common::msg::{PlantState, SensorSample, Telemetry, TorqueSample};
use common::observe::{self, Node, NodeId};
use common::report;

use crate::peers::{spawn, Peer, Tether};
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
    fn all_subscribed_by(&self, node: &NodeId) -> bool {
        observe::subscribed_by(&self.sensor, node)
            && observe::subscribed_by(&self.torque, node)
            && observe::subscribed_by(&self.plant_state, node)
            && observe::subscribed_by(&self.telemetry, node)
    }
}

/// Starts logger-proc on `prefix`, recording to `<out>/logger.csv` (and
/// whatever `extra` asks for), and returns once it is subscribed to every
/// service. Before the loop, so polling every 5 ms disturbs nothing.
pub fn start_logger(
    bin: &Path,
    prefix: &str,
    out: &Path,
    extra: &[String],
    tether: Tether,
) -> Result<Peer, LaunchError> {
    // Opened before the logger starts: the two never race to create them.
    let services = Services::open(prefix)?;
    let mut args = vec![
        "--prefix".to_string(),
        prefix.to_string(),
        "--out".into(),
        out.join(report::LOGGER_CSV).display().to_string(),
        "--wait-for-loop".into(),
        "30".into(),
    ];
    args.extend_from_slice(extra);
    let mut logger = spawn("logger-proc", bin, &args, out, report::LOGGER_LOG, tether)?;
    let started = Instant::now();
    loop {
        if let Some(node) = observe::node_of_process(logger.child.id())? {
            if services.all_subscribed_by(&node) {
                return Ok(logger);
            }
        }
        if let Ok(Some(st)) = logger.child.try_wait() {
            // Its last words reach the pipe before its end.
            logger.join_reader();
            return Err(LaunchError::Logger {
                how: LoggerProblem::Ended(st),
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
