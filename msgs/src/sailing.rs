//! `[control.sailing]`: settings of the controller that plans with what one sail can
//! really do (`control.law = "sailing"`).

use serde::{Deserialize, Serialize};

/// Settings of the realizable-force controller.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SailingConfig {}
