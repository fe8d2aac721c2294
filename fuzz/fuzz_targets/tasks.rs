//! The wire's values, as any process of the same user may publish them,
//! through the real cycles (`run_controller`, `run_plant`) against
//! scripted peers on a fake clock (`flexjoint_runtime::fake`): sensor
//! samples of any seq, time, angle and flags into the controller, torque
//! answers of any seq and value into the plant. Each 32 bytes of input are
//! one sample: seq, sim_time, y (or u) and flags, little-endian. Beyond
//! "no panic": every torque the controller sends answers a sample it
//! received, and every torque the plant applies is finite and within
//! ±u_max.
#![no_main]
use std::cell::RefCell;
use std::rc::Rc;

use flexjoint_control::config::Config;
use flexjoint_control::watchdog::SafeTorque;
use flexjoint_rt::clock::{Clock, Wake};
use flexjoint_runtime::controller::{ControllerPorts, ControllerSchedule, TestTools};
use flexjoint_runtime::fake::{Arrivals, FakeClock, Published};
use flexjoint_runtime::{ControllerTask, PlantPorts, PlantSchedule, PlantTask, Runner};
use flexjoint_wire::msg::{SensorSample, Telemetry, TorqueSample};
use libfuzzer_sys::fuzz_target;

const T: u64 = 1_000_000;
const START: u64 = 1_000_000_000;

struct Word<'a>(&'a [u8]);
impl Word<'_> {
    fn u64(&self, i: usize) -> u64 {
        u64::from_le_bytes(self.0[8 * i..8 * i + 8].try_into().unwrap())
    }
    fn f64(&self, i: usize) -> f64 {
        f64::from_bits(self.u64(i))
    }
}

fn controller(cfg: &Config, data: &[u8]) {
    let clock = FakeClock::at(START);
    let sensor = Arrivals::new(&clock);
    let mut received = Vec::new();
    for (k, chunk) in data.chunks_exact(32).enumerate() {
        let w = Word(chunk);
        let s = SensorSample {
            seq: w.u64(0),
            t_sample_ns: START + k as u64 * T,
            sim_time: w.f64(1),
            y: w.f64(2),
            flags: w.u64(3) as u32,
            reserved: 0,
        };
        sensor.push(s.t_sample_ns + 1_000, s);
        received.push(s.seq);
    }
    let torque = Published::new();
    let sent = Rc::clone(&torque.sent);
    let mut ports = ControllerPorts {
        sensor,
        torque,
        telemetry: Published::<Telemetry>::new(),
    };
    let schedule = ControllerSchedule {
        period_ns: T,
        first_sample_ns: 100 * T,
        plant_timeout_ns: 50 * T,
        record_rows: 64,
        tools: TestTools::default(),
        warm_path: true,
    };
    let mut task = ControllerTask::new(cfg).expect("the default configuration builds");
    let _ = Runner::new(clock).run_controller(&mut task, &mut ports, &schedule, &mut ());
    for t in sent.borrow().iter() {
        assert!(
            received.contains(&t.seq),
            "torque for seq {} never received",
            t.seq
        );
    }
}

fn plant(cfg: &Config, data: &[u8]) {
    let clock = FakeClock::at(START);
    let torque = Arrivals::<TorqueSample>::new(&clock);
    let queue = torque.queue();
    let answers: Rc<RefCell<Vec<(u64, f64)>>> = Rc::new(RefCell::new(
        data.chunks_exact(32)
            .map(|c| (Word(c).u64(0), Word(c).f64(2)))
            .collect(),
    ));
    let cycles = answers.borrow().len() as u64;
    let peer_clock = clock.clone();
    let script = Rc::clone(&answers);
    // The peer answers sample k with the input's k-th (seq, u), 10 µs on.
    let sensor = Published::to(move |s: &SensorSample| {
        if let Some(&(seq, u)) = script.borrow().get(s.seq as usize) {
            let at = peer_clock.now_ns() + 10_000;
            let t = TorqueSample {
                seq,
                t_sample_ns: s.t_sample_ns,
                t_recv_ns: at,
                t_send_ns: at,
                u,
                flags: 0,
                reserved: 0,
            };
            queue.borrow_mut().push_back((at, t));
        }
    });
    let state = Published::new();
    let states = Rc::clone(&state.sent);
    let mut ports = PlantPorts {
        sensor,
        state,
        torque,
        telemetry: Arrivals::<Telemetry>::new(&clock),
    };
    let schedule = PlantSchedule {
        cycles,
        warmup_cycles: 0,
        period_ns: T,
        budget_ns: T / 2,
        wake: Wake::Spin,
        lead_ns: 2 * T,
        warm_path: true,
        learn_margin: false,
        safe_after: 3,
        resume_after: 2,
        record_rows: 64,
        lockstep: None,
        late_wake: None,
        skip_publish: None,
    };
    let mut task = PlantTask::new(cfg, SafeTorque::Zero, 0.5);
    let _ = Runner::new(clock).run_plant(&mut task, &mut ports, &schedule, &mut ());
    let u_max = cfg.controller.u_max;
    for row in states.borrow().iter() {
        assert!(
            row.u.is_finite() && row.u.abs() <= u_max,
            "seq {} applied {}",
            row.seq,
            row.u
        );
    }
}

fuzz_target!(|data: &[u8]| {
    // A few hundred cycles at most: the cycle, not the input's length, is
    // what is under test.
    let data = &data[..data.len().min(32 * 256)];
    let cfg = Config::default();
    controller(&cfg, data);
    plant(&cfg, data);
});
