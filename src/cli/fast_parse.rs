//! The command line parsed by the named subcommand's parser alone. clap's
//! derive builds every subcommand's parser before it parses (about 0.27 ms,
//! a tenth of a 16-pose calibration's whole process). Anything the lone
//! parser does not accept (help, version, errors, an option before the
//! subcommand) goes to the whole parser, which reports it as it always did.

use super::{
    calib_cmds, export_cmd, kin_cmds, method_cmd, new_robot_cmd, plan_cmd, validate_cmd, Cli,
};
use clap::{Args, FromArgMatches, Parser};
use std::ffi::OsString;

/// The arguments of this process, parsed.
pub(super) fn parse() -> Cli {
    let args: Vec<OsString> = std::env::args_os().collect();
    lone_parse(&args).unwrap_or_else(|| Cli::parse_from(args))
}

/// `args` parsed by the parser of the subcommand they name, or `None`
/// when that parser does not accept them.
fn lone_parse(args: &[OsString]) -> Option<Cli> {
    let name = args.get(1)?.to_str()?;
    let matches = with_globals(lone(name)?).try_get_matches_from(args).ok()?;
    Cli::from_arg_matches(&matches).ok()
}

/// The top-level parser with only `sub`: the global options of [`Cli`].
fn with_globals(sub: clap::Command) -> clap::Command {
    clap::Command::new("hexcal")
        .arg(
            clap::Arg::new("quiet")
                .long("quiet")
                .global(true)
                .action(clap::ArgAction::SetTrue),
        )
        .subcommand(sub)
}

/// The parser of subcommand `name` alone, as the derive builds it.
fn lone(name: &str) -> Option<clap::Command> {
    type Augment = fn(clap::Command) -> clap::Command;
    const SUBCOMMANDS: [(&str, Augment); 14] = [
        ("example-robot", kin_cmds::ExampleRobotArgs::augment_args),
        ("new-robot", new_robot_cmd::NewRobotArgs::augment_args),
        ("ik", kin_cmds::IkArgs::augment_args),
        ("fk", kin_cmds::FkArgs::augment_args),
        ("perturb", kin_cmds::PerturbArgs::augment_args),
        ("poses", kin_cmds::PosesArgs::augment_args),
        ("simulate", kin_cmds::SimulateArgs::augment_args),
        ("calibrate", calib_cmds::CalibrateArgs::augment_args),
        ("observe", calib_cmds::ObserveArgs::augment_args),
        ("plan", plan_cmd::PlanArgs::augment_args),
        ("validate", validate_cmd::ValidateArgs::augment_args),
        ("demo", kin_cmds::DemoArgs::augment_args),
        ("method", method_cmd::MethodArgs::augment_args),
        ("export", export_cmd::ExportArgs::augment_args),
    ];
    let &(name, augment) = SUBCOMMANDS.iter().find(|(n, _)| *n == name)?;
    Some(augment(clap::Command::new(name)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// What parsing depends on in a parser: its arguments (id, names,
    /// required, global, value count, action) and its subcommands, in
    /// order, recursively.
    fn shape(c: &clap::Command) -> Vec<String> {
        let mut out: Vec<String> = c
            .get_arguments()
            .filter(|a| !matches!(a.get_id().as_str(), "help" | "version"))
            .map(|a| {
                format!(
                    "{} {:?} {:?} {} {} {:?} {:?}",
                    a.get_id(),
                    a.get_long(),
                    a.get_short(),
                    a.is_required_set(),
                    a.is_global_set(),
                    a.get_num_args(),
                    a.get_action()
                )
            })
            .collect();
        for s in c.get_subcommands() {
            out.push(format!("sub {}", s.get_name()));
            out.extend(shape(s));
        }
        out
    }

    /// Every subcommand's lone parser has the arguments of the whole
    /// parser's, and the globals are the same.
    #[test]
    fn lone_parsers_have_the_whole_parsers_arguments() {
        let whole = Cli::command();
        let mut names = 0;
        for sub in whole.get_subcommands() {
            let lone = lone(sub.get_name()).expect("every subcommand has a lone parser");
            assert_eq!(shape(&lone), shape(sub), "{}", sub.get_name());
            let top = with_globals(lone);
            assert_eq!(
                shape(&top).first(),
                shape(&whole).first(),
                "globals with {}",
                sub.get_name()
            );
            names += 1;
        }
        assert_eq!(names, 14);
    }

    /// The lone parser gives what the whole parser gives, and leaves help,
    /// errors and options before the subcommand to it.
    #[test]
    fn lone_parsing_agrees_with_the_whole_parser() {
        let args = |s: &str| -> Vec<OsString> { s.split(' ').map(OsString::from).collect() };
        let ok =
            args("hexcal calibrate --robot r.toml --data d.csv --method m1 --out c.toml --quiet");
        let cli = lone_parse(&ok).expect("a plain calibrate line parses alone");
        assert!(cli.quiet);
        assert!(matches!(cli.command, super::super::Command::Calibrate(_)));
        for refused in [
            "hexcal calibrate --help",
            "hexcal --quiet calibrate --robot r.toml",
            "hexcal calibrate --no-such-flag",
            "hexcal --version",
            "hexcal no-such-command",
        ] {
            assert!(lone_parse(&args(refused)).is_none(), "{refused}");
        }
    }
}
