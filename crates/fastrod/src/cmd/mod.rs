//! One module per subcommand.

pub mod arm;
pub mod markers;
pub mod reduce;
pub mod sample;
pub mod train;
