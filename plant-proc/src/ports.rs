//! The plant's ends of the wire, and the wait for a controller.

use std::time::Duration;

use common::channel::{ChannelError, Claim, LoopServices, PeerClaim, Role};
use common::msg::{PlantState, SensorSample, Telemetry, TorqueSample};
use common::port::Sender;
use common::rt::nap::Hybrid;
use common::rt::{self, Wake};
use common::wait::{Receiver, WaitStrategy};

use crate::args::PlantError;

/// How the plant waits for t_k under each strategy: the event strategy
/// sleeps (nothing notifies the plant of time).
pub fn wake(strategy: WaitStrategy, hybrid: Hybrid) -> Wake {
    match strategy.resolved() {
        WaitStrategy::Spin => Wake::Spin,
        WaitStrategy::Event => Wake::Sleep,
        _ => Wake::Hybrid {
            margin_ns: hybrid.margin_ns,
            slice_ns: hybrid.slice_ns,
        },
    }
}

pub type CyclePorts = flexjoint_runtime::PlantPorts<
    Sender<SensorSample>,
    Sender<PlantState>,
    Receiver<TorqueSample>,
    Receiver<Telemetry>,
>;

/// Telemetry samples the plant's subscriber holds between two drains (the
/// controller publishes one per answer; the plant drains every cycle).
const TELEMETRY_BUFFER: usize = 4;

/// The services and ports; the node is kept alive with them.
pub struct Ports {
    pub cycle: CyclePorts,
    /// `<prefix>/owner/controller`: a controller is there once it has a publisher.
    controller_owner: PeerClaim,
    _claim: Claim,
    services: LoopServices,
}

pub fn open(prefix: &str, strategy: WaitStrategy, hybrid: Hybrid) -> Result<Ports, ChannelError> {
    let svc = LoopServices::open(Role::Plant, prefix, |n| &n.plant_state)?;
    let state = svc.observation::<PlantState>(|n| &n.plant_state)?;
    let telemetry = svc.observation::<Telemetry>(|n| &n.telemetry)?;
    let (node, names) = (&svc.node, &svc.names);
    let senders = (|| {
        Ok((
            Sender::open(node, &svc.sensor, &names.sensor_event, strategy)?,
            Sender::plain(&state)?,
        ))
    })();
    let (sensor, state) = senders.map_err(|e| svc.second_of_role(e))?;
    let cycle = CyclePorts {
        sensor,
        state,
        // Only the controller's samples: any process of the same user may
        // publish on these services (docs/reliability.md §12).
        torque: Receiver::open(node, &svc.torque, &names.torque_event, strategy, hybrid)?
            .only_from(svc.peer_publishers()?),
        // Drained without waiting: no listener whatever the strategy.
        telemetry: Receiver::polled(&telemetry, TELEMETRY_BUFFER)?
            .only_from(svc.peer_publishers()?),
    };
    Ok(Ports {
        cycle,
        controller_owner: svc.peer_claim()?,
        _claim: svc.claim()?,
        services: svc,
    })
}

impl Ports {
    /// Waits until a controller holds its claim (taken once its ports are
    /// open), publishes torques and reads the sensor; false if a stop
    /// request came first. A claim never crosses an iceoryx2 link, so
    /// ports on the data services without a local claim are a link's
    /// relays: with `allow_remote` they are taken as a controller on
    /// another host, otherwise the wait ends refusing them by name.
    pub fn wait_for_controller(
        &mut self,
        prefix: &str,
        limit_s: f64,
        allow_remote: bool,
    ) -> Result<bool, PlantError> {
        let give_up = rt::now_ns() + (limit_s * 1e9) as u64;
        let names = &self.services.names;
        loop {
            let claimed = self.controller_owner.held();
            let ports = self.services.controller_ports_up();
            if ports && (claimed || allow_remote) {
                if !claimed {
                    common::say!(
                        "plant-proc: no local controller: served through an iceoryx2 link (--allow-remote-controller), the loop closes over the network"
                    );
                    // The link's relays publish here, and hold no claim.
                    self.cycle.torque.from_anyone();
                    self.cycle.telemetry.from_anyone();
                }
                return Ok(true);
            }
            if rt::stop_requested() {
                return Ok(false);
            }
            if rt::now_ns() >= give_up {
                return Err(if ports {
                    PlantError::RemoteController {
                        owner: names.owner_controller.to_string(),
                        torque: names.torque.to_string(),
                        sensor: names.sensor.to_string(),
                        waited_s: limit_s,
                    }
                } else {
                    PlantError::NoController {
                        prefix: prefix.to_string(),
                        waited_s: limit_s,
                    }
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}
