//! A controller that plans with what one sail can really do (`control.law = "sailing"`).

use crate::controller::Controller;
use msgs::{Command, Estimate};

/// State the sailing controller keeps between steps.
#[derive(Clone, Debug, Default)]
pub struct SailingState {}

/// The command of step `est.step` for `control.law = "sailing"`.
pub fn command(ctrl: &mut Controller, est: &Estimate) -> Command {
    ctrl.thesis_command(est)
}
