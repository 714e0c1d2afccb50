//! One module per subcommand.

pub mod arm;
pub mod markers;
pub mod simulate;
