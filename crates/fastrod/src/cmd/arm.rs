//! `fastrod arm list` and `fastrod arm show`.

use std::io::Write;

use anyhow::Context;
use clap::{Subcommand, ValueEnum};
use fastrod_core::{Arm, integrate};

/// `fastrod arm …`
#[derive(Subcommand)]
pub enum ArmCommand {
    /// List the built-in arms.
    List,
    /// Print an arm description (stdout: a file `fastrod` reads back) and its derived
    /// quantities (stderr). The description is the rod and its markers only: read back by
    /// `fastrod simulate`, it gets a plain setup without actuators. With `--setup`, print
    /// the simulation setup instead (clamp, gravity, damping, actuators; its `arm` names
    /// the arm), which `fastrod simulate` reads back with its actuators.
    Show {
        /// A preset name (`br2`, `octopus`) or an arm file (.toml, .json).
        arm: String,
        /// Output format of the description.
        #[arg(long, value_enum, default_value_t = Format::Toml)]
        format: Format,
        /// Print the simulation setup (TOML) instead of the arm description.
        #[arg(long)]
        setup: bool,
    },
}

/// Description formats.
#[derive(Clone, Copy, ValueEnum)]
pub enum Format {
    /// TOML.
    Toml,
    /// JSON.
    Json,
}

/// Runs `fastrod arm …`.
pub fn run(command: ArmCommand) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match command {
        ArmCommand::List => {
            for name in fastrod_core::arm::PRESETS {
                let arm = Arm::preset(name)?;
                writeln!(
                    out,
                    "{name:10} {} elements, L = {} m, {} markers, free strains {}",
                    arm.elements(),
                    arm.length(),
                    arm.marker_count(),
                    arm.free_strains()
                        .components()
                        .map(|c| c.name())
                        .collect::<Vec<_>>()
                        .join(" ")
                )?;
            }
        }
        ArmCommand::Show {
            arm: name,
            setup: true,
            format,
        } => {
            let setup = fastrod_sim::SimulationSetup::resolve(&name)
                .with_context(|| format!("cannot load the setup of `{name}`"))?;
            let mut spec = setup.spec.clone();
            spec.arm = name.clone();
            match format {
                Format::Toml => write!(
                    out,
                    "# simulation setup of `{name}` (fastrod simulate reads it back)\n{}",
                    toml::to_string(&spec).context("cannot write the setup as TOML")?
                )?,
                Format::Json => writeln!(out, "{}", serde_json::to_string_pretty(&spec)?)?,
            }
            out.flush()?;
            let names = setup.actuator_names();
            eprintln!(
                "# actuators: {}",
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names.join(", ")
                }
            );
        }
        ArmCommand::Show {
            arm,
            format,
            setup: false,
        } => {
            let actuators = fastrod_sim::SimulationSetup::resolve(&arm)
                .map(|s| s.actuator_names())
                .unwrap_or_default();
            let arm = Arm::resolve(&arm).with_context(|| format!("cannot load arm `{arm}`"))?;
            match format {
                Format::Toml => write!(out, "{}", arm.to_toml_string())?,
                Format::Json => writeln!(out, "{}", serde_json::to_string_pretty(arm.spec())?)?,
            }
            out.flush()?;
            eprint!("{}", derived_summary(&arm));
            if !actuators.is_empty() {
                eprintln!(
                    "# note: this is the arm description only; read back, it has no actuators ({} are in its setup): `fastrod arm show {} --setup` prints the simulation setup with them",
                    actuators.join(", "),
                    arm.name()
                );
            }
        }
    }
    Ok(())
}

/// Mass, stiffness at base and tip, marker positions in the straight pose.
fn derived_summary(arm: &Arm) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let b = arm.bend_stiffness();
    let sh = arm.shear_stiffness();
    let v = |x: fastrod_core::Vec3| format!("({:.4e}, {:.4e}, {:.4e})", x[0], x[1], x[2]);
    let _ = writeln!(s, "# derived quantities of `{}`", arm.name());
    let _ = writeln!(
        s,
        "#   mass                      {:.4e} kg",
        arm.total_mass()
    );
    let _ = writeln!(
        s,
        "#   bend/twist B (base, tip)  {} / {} N m²",
        v(b[0]),
        v(b[b.len() - 1])
    );
    let _ = writeln!(
        s,
        "#   shear/stretch S (base, tip) {} / {} N",
        v(sh[0]),
        v(sh[sh.len() - 1])
    );
    let _ = writeln!(
        s,
        "#   radius (base, tip)        {:.4e} / {:.4e} m",
        arm.element_radius()[0],
        arm.element_radius()[arm.elements() - 1]
    );
    let straight = integrate(arm, arm.rest_strain());
    let poses = fastrod_core::MarkerFrame::exact(arm, arm.rest_strain());
    let _ = writeln!(s, "#   markers in the straight pose:");
    for (m, x) in poses.position.iter().enumerate() {
        let _ = writeln!(
            s,
            "#     s = {:.5} m  x = ({:+.5}, {:+.5}, {:+.5}) m",
            arm.marker_arc_lengths()[m],
            x[0],
            x[1],
            x[2]
        );
    }
    let tip = straight.tip();
    let _ = writeln!(
        s,
        "#   tip in the straight pose   ({:+.5}, {:+.5}, {:+.5}) m",
        tip[0], tip[1], tip[2]
    );
    s
}
