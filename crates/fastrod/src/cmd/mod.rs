//! One module per subcommand.

pub mod arm;
pub mod bench;
pub mod demo;
pub mod markers;
pub mod reconstruct;
pub mod reduce;
pub mod sample;
pub mod simulate;
pub mod train;
