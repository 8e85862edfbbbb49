//! [`HostReplica`]: a second instance of the host firmware behind the [`ExternalFirmware`]
//! interface.
//!
//! It agrees with its robot's host shadow by construction (same image, same booted
//! configuration, same inputs), so a scenario with replica robots must report no mismatch and
//! evolve exactly as one without them. That makes it the reference for the external-firmware
//! wiring, and a base for users' own firmware models: wrap it and change what the model does
//! differently (a fault, a slower radio), and the scenario reports where the outputs part.

use crate::kilobot::{ExternalFirmware, ExternalOutput, SharedImage, SimController, World};
use firmware::message::KiloMessage;
use firmware::ControllerConfig;

/// The host firmware's controller run as an external firmware.
pub struct HostReplica {
    controller: SimController,
    outgoing: KiloMessage,
}

impl HostReplica {
    /// A controller for `image` booted with `config` (a robot's `World::robot_config`, which
    /// already holds the seed its HAL drew at boot).
    pub fn new(image: SharedImage, config: ControllerConfig) -> Self {
        let mut controller = SimController::new(image, config);
        controller.take_outgoing_changed();
        let outgoing = controller.outgoing();
        HostReplica {
            controller,
            outgoing,
        }
    }

    /// A replica of robot `robot` of `world`: its image and booted configuration. Fails for
    /// a robot that does not exist or whose firmware refused the image.
    pub fn for_robot(world: &World, robot: usize) -> Result<Self, String> {
        let r = world
            .robots()
            .get(robot)
            .ok_or_else(|| format!("no robot {robot}"))?;
        let c = &r.firmware.controller;
        let image = c
            .policy()
            .map(|v| v.store().clone())
            .ok_or_else(|| format!("robot {robot} has no valid policy ({:?})", c.status()))?;
        Ok(HostReplica::new(image, *c.config()))
    }

    /// The controller (state queries in tests).
    pub fn controller(&self) -> &SimController {
        &self.controller
    }
}

impl ExternalFirmware for HostReplica {
    fn describe(&self) -> String {
        format!(
            "host firmware replica of robot id {}",
            self.controller.config().robot_id
        )
    }

    fn boot_outgoing(&self) -> KiloMessage {
        self.outgoing
    }

    fn pass(
        &mut self,
        now: u32,
        received: &[(KiloMessage, u16)],
    ) -> Result<ExternalOutput, String> {
        let mut accepted = 0u32;
        for (i, (msg, d)) in received.iter().enumerate() {
            if self.controller.on_raw_message(msg, *d) {
                accepted |= 1u32.checked_shl(i as u32).unwrap_or(0);
            }
        }
        let cmd = self.controller.step(now);
        if self.controller.take_outgoing_changed() {
            self.outgoing = self.controller.outgoing();
        }
        Ok(ExternalOutput {
            left: cmd.left,
            right: cmd.right,
            led: cmd.led.packed(),
            outgoing: self.outgoing,
            accepted,
        })
    }
}
