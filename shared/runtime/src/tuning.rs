//! A ground station's gain changes, as a stage takes them between two steps.

use crate::ports::Input;
use rtflight_laws::stages::Tuning;

/// The ground station's newest gain change on `input` when it is not the one `applied` yet
/// (and every gain in it is finite); `applied` becomes its revision.
pub fn new_tuning(input: &Input<rtflight_msg::TuningMsg>, applied: &mut u32) -> Option<Tuning> {
    let t = input
        .latest_received()
        .filter(|t| t.value.revision != *applied)?
        .value
        .tuning()?;
    *applied = t.revision;
    Some(t)
}
