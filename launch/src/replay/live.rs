//! A real `controller-proc` on a private prefix, with this process as its
//! plant in lockstep: one recorded sample out, its torque and telemetry
//! back, the next sample.

use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

use common::channel::{self, Ipc, Kind, PubSubFactory, ServiceNames};
use common::channel::{Node, Publisher, Subscriber};
use common::config::Config;
use common::msg::{flags, SensorSample, Telemetry, TorqueSample};
use common::observe::Payload;
use common::rt::{now_ns, CpuLatency};
use common::spec::{Cores, LoopSpec};
use common::wait::WaitStrategy;
use flexjoint_recording::{Recording, Row};

use super::compare::Answer;
use super::drive::Replayed;
use super::ReplayError;
use crate::peers::{self, Peer, Tether};
use crate::Role;

/// How long controller-proc may take to start and join the services.
const START_TIMEOUT: Duration = Duration::from_secs(30);

/// controller-proc's spec and its stderr, in the replay's folder.
const SPEC: &str = "replay-spec.toml";
const LOG: &str = "controller-proc.log";

/// Fields drop in order: ports, services, node.
struct Ports {
    sensor: Publisher<Ipc, SensorSample, ()>,
    torque: Subscriber<Ipc, TorqueSample, ()>,
    telemetry: Subscriber<Ipc, Telemetry, ()>,
    sensor_service: PubSubFactory<Ipc, SensorSample, ()>,
    torque_service: PubSubFactory<Ipc, TorqueSample, ()>,
    _telemetry_service: PubSubFactory<Ipc, Telemetry, ()>,
    /// The replay stands in for the plant: it holds the plant's claim.
    _claim: channel::Claim,
    _node: Node<Ipc>,
}

impl Ports {
    fn open(names: &ServiceNames) -> Result<Self, ReplayError> {
        let node = channel::node_for("replay", &[&names.sensor, &names.torque, &names.telemetry])?;
        let sensor_service = channel::pubsub(&node, &names.sensor, Kind::Loop)?;
        let torque_service = channel::pubsub(&node, &names.torque, Kind::Loop)?;
        let telemetry_service = channel::pubsub(&node, &names.telemetry, Kind::Observation)?;
        Ok(Self {
            _claim: channel::claim(&node, names, channel::Role::Plant)?,
            sensor: channel::publisher(&sensor_service)?,
            torque: channel::subscriber(&torque_service, 2)?,
            telemetry: channel::subscriber(&telemetry_service, 8)?,
            sensor_service,
            torque_service,
            _telemetry_service: telemetry_service,
            _node: node,
        })
    }

    /// controller-proc reads the sensor and publishes torques.
    fn joined(&self) -> bool {
        channel::publishers(&self.torque_service) >= 1
            && channel::subscribers(&self.sensor_service) >= 1
    }
}

/// The controller-proc being replayed to, a peer of the launcher's.
pub struct Live {
    peer: Peer,
    ports: Ports,
    timeout_ns: u64,
    /// Its spec and log; removed at the end unless it is the caller's.
    dir: PathBuf,
    keep_dir: bool,
    /// The seq after the last one sent.
    next_seq: Option<u64>,
}

impl Live {
    /// Starts `binary` (a controller-proc) with `cfg` on a prefix of its
    /// own, its spec and log in `out` (or a temporary folder), and waits
    /// until it has joined.
    pub fn start(
        cfg: &Config,
        rec: &Recording,
        binary: &Path,
        answer_timeout: Duration,
        out: Option<&Path>,
    ) -> Result<Self, ReplayError> {
        let stamp = now_ns();
        let prefix = format!("replay-{}-{stamp}", std::process::id());
        let (dir, keep_dir) = match out {
            Some(d) => (d.to_path_buf(), true),
            None => (std::env::temp_dir().join(&prefix), false),
        };
        std::fs::create_dir_all(&dir).map_err(ReplayError::io("create", &dir))?;
        let spec = spec(cfg, rec, &prefix);
        let spec_path = dir.join(SPEC);
        std::fs::write(&spec_path, spec.to_toml()).map_err(ReplayError::io("write", &spec_path))?;
        let names = ServiceNames::new(&prefix)?;
        // Subscribed before controller-proc starts: its first answer reaches us.
        let ports = Ports::open(&names)?;
        let args = [
            "--spec",
            &spec_path.display().to_string(),
            "--wait-for-plant",
            "30",
            "--plant-timeout",
            "60",
        ]
        .map(String::from);
        let peer = peers::spawn(
            Role::Controller.name(),
            binary,
            &args,
            &dir,
            LOG,
            Tether::Free,
        )?;
        let mut live = Self {
            peer,
            ports,
            timeout_ns: answer_timeout.as_nanos().try_into().unwrap_or(u64::MAX),
            dir,
            keep_dir,
            next_seq: None,
        };
        live.wait_joined()?;
        Ok(live)
    }

    fn wait_joined(&mut self) -> Result<(), ReplayError> {
        let started = Instant::now();
        while !self.ports.joined() {
            if let Some(status) = self.peer.child.try_wait().ok().flatten() {
                return Err(self.failed(format!(
                    "controller-proc ended before the replay ({status})"
                )));
            }
            if started.elapsed() > START_TIMEOUT {
                return Err(self.failed("controller-proc did not join its services within 30 s"));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(())
    }

    /// `what`, with what controller-proc said (all of it, if it ended).
    fn failed(&mut self, what: impl Into<std::borrow::Cow<'static, str>>) -> ReplayError {
        if self.peer.child.try_wait().ok().flatten().is_some() {
            self.peer.join_reader();
        }
        ReplayError::Controller {
            what: what.into(),
            stderr: self.peer.stderr().trim_end().to_string(),
        }
    }

    /// Sends END (seq = the number of rows) and waits for controller-proc
    /// to end well.
    pub fn finish(mut self, rows: u64) -> Result<(), ReplayError> {
        let end = SensorSample {
            seq: rows,
            t_sample_ns: now_ns(),
            sim_time: f64::NAN,
            flags: flags::END,
            ..Default::default()
        };
        let _ = channel::publish(&self.ports.sensor, end);
        let started = Instant::now();
        let status = loop {
            match self.peer.child.try_wait() {
                Ok(Some(status)) => break Some(status),
                Ok(None) if started.elapsed() < Duration::from_secs(10) => {
                    std::thread::sleep(Duration::from_millis(2));
                }
                _ => break None,
            }
        };
        match status {
            Some(s) if s.success() => Ok(()),
            Some(s) => Err(self.failed(format!("controller-proc ended with {s}"))),
            None => Err(self.failed("controller-proc did not end within 10 s of END")),
        }
    }

    /// Spins until `sub` has the sample of `seq`, or says why not.
    fn wait_for<T: Payload + Copy>(
        sub: &Subscriber<Ipc, T, ()>,
        child: &mut Child,
        seq: u64,
        seq_of: fn(&T) -> u64,
        deadline: u64,
    ) -> Result<T, NotAnswered> {
        let mut spins = 0u32;
        loop {
            match sub.receive() {
                Ok(Some(s)) if seq_of(&s) == seq => return Ok(*s),
                Ok(_) => {}
                Err(e) => return Err(NotAnswered::Receive(Box::new(e))),
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(1 << 14) {
                if now_ns() > deadline {
                    return Err(NotAnswered::Late);
                }
                if let Some(status) = child.try_wait().ok().flatten() {
                    return Err(NotAnswered::Ended(status));
                }
            }
            std::hint::spin_loop();
        }
    }
}

/// Why a replayed sample got no answer.
#[derive(Debug, thiserror::Error)]
enum NotAnswered {
    #[error("receive failed: {0:?}")]
    Receive(Box<dyn std::error::Error + Send + Sync>),
    #[error("no answer in time")]
    Late,
    #[error("controller-proc ended ({0})")]
    Ended(std::process::ExitStatus),
}

impl Replayed for Live {
    fn answer(&mut self, row: &Row) -> Result<Answer, ReplayError> {
        let mut sample = row.sample();
        sample.t_sample_ns = now_ns();
        sample.flags &= !flags::END;
        channel::publish(&self.ports.sensor, sample).map_err(|e| ReplayError::Publish {
            seq: row.seq,
            why: format!("{e:?}"),
        })?;
        let deadline = now_ns().saturating_add(self.timeout_ns);
        let (p, child) = (&self.ports, &mut self.peer.child);
        let got =
            Self::wait_for(&p.torque, child, row.seq, |t| t.seq, deadline).and_then(|torque| {
                Self::wait_for(&p.telemetry, child, row.seq, |t| t.seq, deadline)
                    .map(|tel| (torque, tel))
            });
        let (torque, tel) = got.map_err(|why| self.failed(format!("seq {}: {why}", row.seq)))?;
        // Not on the wire: controller-proc coasts over the seqs it was not sent.
        let coasted = self.next_seq.map_or(0, |expect| row.seq - expect);
        self.next_seq = Some(row.seq + 1);
        Ok(Answer {
            u: torque.u,
            u_law: tel.u,
            z_hat: tel.z_hat,
            theta: tel.theta,
            eta: tel.eta,
            s: tel.s,
            coasted,
        })
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        if self.peer.child.try_wait().ok().flatten().is_none() {
            let _ = self.peer.child.kill();
            let _ = self.peer.child.wait();
        }
        // Its log is whole before its folder goes.
        self.peer.join_reader();
        if !self.keep_dir {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// The loop controller-proc joins: the replayed scenario, spinning, on no
/// core of its own, no real-time set-up; as long as the recording.
fn spec(cfg: &Config, rec: &Recording, prefix: &str) -> LoopSpec {
    let mut scenario = cfg.clone();
    scenario.sim.duration = rec.trailer.rows.max(1) as f64 / cfg.sim.rate;
    LoopSpec {
        prefix: prefix.to_string(),
        wait: WaitStrategy::Spin,
        cpu_latency: CpuLatency::Off,
        cores: Cores {
            plant: None,
            controller: None,
        },
        scenario,
        ..LoopSpec::default()
    }
}
