//! What every process of the stack does first, whatever it is.

use crate::args::StackArgs;
use crate::signals;
use iceoryx2::prelude::*;

/// What every process does first: the signal handlers, the parent-death check (a
/// supervised process stops when its supervisor dies), iceoryx2's log level, and the
/// deprecated spellings of its command line.
pub fn prepare(name: &str, stack: &mut StackArgs) {
    signals::install();
    signals::check_parent();
    iceoryx2::prelude::set_log_level(LogLevel::Error);
    stack.settle_deprecated(name);
}
