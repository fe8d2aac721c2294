//! The controller's ends of the wire.

use std::time::Duration;

use common::channel::{ChannelError, Claim, LoopServices, PeerClaim, Role};
use common::msg::{SensorSample, Telemetry, TorqueSample};
use common::port::Sender;
use common::rt;
use common::rt::nap::Hybrid;
use common::wait::{Receiver, WaitStrategy};

use crate::args::ControllerError;

/// Where the plant this controller is about to serve runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlantAt {
    /// A process on this machine holds the plant's claim.
    ThisMachine,
    /// Samples came with no local claim: through an iceoryx2 link.
    AnotherHost,
    /// Neither yet when a stop was requested.
    Unknown,
}

pub type CyclePorts = flexjoint_runtime::ControllerPorts<
    Receiver<SensorSample>,
    Sender<TorqueSample>,
    Sender<Telemetry>,
>;

/// The ports; the node is kept alive with them.
pub struct Ports {
    pub cycle: CyclePorts,
    /// `<prefix>/sensor`, for messages.
    pub sensor_name: String,
    /// Taken once the ports above are open (the plant waits for it).
    _claim: Claim,
    /// `<prefix>/owner/plant`: a plant on this machine holds it.
    plant_owner: PeerClaim,
    services: LoopServices,
}

pub fn open(prefix: &str, strategy: WaitStrategy, hybrid: Hybrid) -> Result<Ports, ChannelError> {
    let svc = LoopServices::open(Role::Controller, prefix, |n| &n.telemetry)?;
    let telemetry = svc.observation::<Telemetry>(|n| &n.telemetry)?;
    let (node, names) = (&svc.node, &svc.names);
    let senders = (|| {
        Ok((
            Sender::open(node, &svc.torque, &names.torque_event, strategy)?,
            Sender::plain(&telemetry)?,
        ))
    })();
    let (torque, telemetry) = senders.map_err(|e| svc.second_of_role(e))?;
    let cycle = CyclePorts {
        torque,
        telemetry,
        // Only the plant's samples: any process of the same user may
        // publish on sensor (docs/reliability.md §12).
        sensor: Receiver::open(node, &svc.sensor, &names.sensor_event, strategy, hybrid)?
            .only_from(svc.peer_publishers()?),
    };
    Ok(Ports {
        cycle,
        sensor_name: names.sensor.to_string(),
        plant_owner: svc.peer_claim()?,
        _claim: svc.claim()?,
        services: svc,
    })
}

impl Ports {
    /// Waits, before the first cycle, until the plant shows where it runs:
    /// its claim on this machine (a plant takes it once its ports are open,
    /// before its first sample), or sensor samples without one. A claim
    /// never crosses an iceoryx2 link (the link cannot open the ownership
    /// service), so samples with no local claim came from another host.
    /// That is refused unless `allow_remote`; no plant at all within
    /// `limit_s` is [`ControllerError::NoPlant`].
    pub fn wait_for_plant(
        &mut self,
        limit_s: f64,
        allow_remote: bool,
    ) -> Result<PlantAt, ControllerError> {
        let give_up = rt::now_ns() + (limit_s * 1e9) as u64;
        loop {
            if self.plant_owner.held() {
                return Ok(PlantAt::ThisMachine);
            }
            if self.cycle.sensor.subscriber.has_samples().unwrap_or(false) {
                if allow_remote {
                    // The link's relay publishes here, and holds no claim.
                    self.cycle.sensor.from_anyone();
                    return Ok(PlantAt::AnotherHost);
                }
                return Err(ControllerError::RemotePlant {
                    prefix: self.services.names.prefix.clone(),
                    service: self.services.names.sensor.to_string(),
                    owner: self.services.names.owner_plant.to_string(),
                });
            }
            if rt::stop_requested() {
                return Ok(PlantAt::Unknown);
            }
            if rt::now_ns() >= give_up {
                return Err(ControllerError::NoPlant {
                    service: self.sensor_name.clone(),
                    prefix: self.services.names.prefix.clone(),
                    waited_s: limit_s,
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}
