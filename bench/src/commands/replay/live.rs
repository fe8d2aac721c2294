//! A real `controller-proc` on a private prefix, with this process as its
//! plant in lockstep: one recorded sample out, its torque and telemetry
//! back, the next sample.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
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
use crate::failure::ChildProblem;
use crate::Failure;

/// How long controller-proc may take to start and join the services.
const START_TIMEOUT: Duration = Duration::from_secs(30);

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
    fn open(names: &ServiceNames) -> Result<Self, Failure> {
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

/// The controller-proc being replayed to.
pub struct Live {
    child: Child,
    ports: Ports,
    timeout_ns: u64,
    /// Its spec and stderr; removed at the end unless it is `--out`.
    dir: PathBuf,
    keep_dir: bool,
    /// The seq after the last one sent.
    next_seq: Option<u64>,
}

impl Live {
    /// Starts controller-proc with `cfg` on a prefix of its own and waits
    /// until it has joined.
    pub fn start(
        cfg: &Config,
        rec: &Recording,
        timeout_s: f64,
        out: Option<&Path>,
    ) -> Result<Self, Failure> {
        let stamp = now_ns();
        let prefix = format!("replay-{}-{stamp}", std::process::id());
        let (dir, keep_dir) = match out {
            Some(d) => (d.to_path_buf(), true),
            None => (std::env::temp_dir().join(&prefix), false),
        };
        std::fs::create_dir_all(&dir).map_err(|e| Failure::io("create", &dir, e))?;
        let spec = spec(cfg, rec, &prefix);
        let spec_path = dir.join("replay-spec.toml");
        std::fs::write(&spec_path, spec.to_toml())
            .map_err(|e| Failure::io("write", &spec_path, e))?;
        let names = ServiceNames::new(&prefix)?;
        // Subscribed before controller-proc starts: its first answer reaches us.
        let ports = Ports::open(&names)?;
        let log = dir.join("controller-proc.log");
        let child = Command::new(controller_binary()?)
            .args(["--spec", &spec_path.display().to_string()])
            .args(["--wait-for-plant", "30", "--plant-timeout", "60"])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(File::create(&log).map_err(|e| Failure::io("create", &log, e))?)
            .spawn()
            .map_err(|e| Failure::Child {
                program: "controller-proc",
                why: ChildProblem::Start(e),
            })?;
        let mut live = Self {
            child,
            ports,
            timeout_ns: (timeout_s * 1e9) as u64,
            dir,
            keep_dir,
            next_seq: None,
        };
        live.wait_joined()?;
        Ok(live)
    }

    fn wait_joined(&mut self) -> Result<(), Failure> {
        let started = Instant::now();
        while !self.ports.joined() {
            if let Some(status) = self.child.try_wait().ok().flatten() {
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

    /// `what`, with what controller-proc said.
    fn failed(&self, what: impl Into<std::borrow::Cow<'static, str>>) -> Failure {
        let log = std::fs::read_to_string(self.dir.join("controller-proc.log")).unwrap_or_default();
        Failure::Child {
            program: "controller-proc",
            why: ChildProblem::Said {
                what: what.into(),
                stderr: log.trim_end().to_string(),
            },
        }
    }

    /// Sends END (seq = the number of rows) and waits for controller-proc
    /// to end well.
    pub fn finish(mut self, rows: u64) -> Result<(), Failure> {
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
            match self.child.try_wait() {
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
    fn answer(&mut self, row: &Row) -> Result<Answer, Failure> {
        let mut sample = row.sample();
        sample.t_sample_ns = now_ns();
        sample.flags &= !flags::END;
        channel::publish(&self.ports.sensor, sample).map_err(|e| Failure::Step {
            step: "cannot publish a sample",
            why: format!("seq {}: {e:?}", row.seq),
        })?;
        let deadline = now_ns() + self.timeout_ns;
        let p = &self.ports;
        let got = Self::wait_for(&p.torque, &mut self.child, row.seq, |t| t.seq, deadline)
            .and_then(|torque| {
                Self::wait_for(&p.telemetry, &mut self.child, row.seq, |t| t.seq, deadline)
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
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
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

/// controller-proc, where the workspace build puts it.
fn controller_binary() -> Result<PathBuf, Failure> {
    Ok(common::cli::sibling_binary("controller-proc")?)
}
