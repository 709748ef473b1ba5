//! The command line as clap parses it, made to read as a new user expects: `--json` and
//! `--quiet` given before the subcommand (`lasermix --json info ROOT`) count as given to it;
//! a negative number is a value (`--jobs -1` is refused by `--jobs`'s own parser, saying what it
//! takes, not with clap's tip to pass `-1` after `--`, which would make it ROOT); and each usage
//! line in an error is the one `--help` shows (`[OPTIONS] --out <OUT> <ROOT>`), not one that
//! lists the options given as if they were required.

use super::Cli;
use clap::{CommandFactory, FromArgMatches};
use std::ffi::OsString;

/// The flags every subcommand that prints takes, accepted before the subcommand too.
const GLOBAL_FLAGS: [&str; 2] = ["--json", "--quiet"];

/// `args` with the [`GLOBAL_FLAGS`] given before the subcommand moved after its arguments (before
/// a `--`, where there is one).
pub fn global_flags_last(args: Vec<OsString>) -> Vec<OsString> {
    let Some(first) = args
        .iter()
        .skip(1)
        .position(|a| !a.to_string_lossy().starts_with('-'))
    else {
        return args;
    };
    let head = &args[1..=first];
    let moved: Vec<OsString> = head
        .iter()
        .filter(|a| GLOBAL_FLAGS.iter().any(|g| *a == g))
        .cloned()
        .collect();
    if moved.is_empty() {
        return args;
    }
    let mut out: Vec<OsString> = std::iter::once(args[0].clone())
        .chain(head.iter().filter(|a| !moved.contains(a)).cloned())
        .chain(args[first + 1..].iter().cloned())
        .collect();
    let at = out.iter().position(|a| a == "--").unwrap_or(out.len());
    out.splice(at..at, moved);
    out
}

/// The clap command of [`Cli`], shaped as the module says.
pub fn command() -> clap::Command {
    let mut cmd = values_may_be_negative(Cli::command());
    cmd.build();
    steady_usage(&mut cmd);
    cmd
}

/// Parses `args` (the program name first).
pub fn parse(args: &[OsString]) -> Result<Cli, clap::Error> {
    let mut cmd = command();
    let matches = cmd.try_get_matches_from_mut(args)?;
    Cli::from_arg_matches(&matches).map_err(|e| e.format(&mut cmd))
}

fn values_may_be_negative(cmd: clap::Command) -> clap::Command {
    cmd.mut_args(|a| {
        if a.get_action().takes_values() {
            a.allow_negative_numbers(true)
        } else {
            a
        }
    })
    .mut_subcommands(values_may_be_negative)
}

/// Every (built) subcommand's usage fixed to what its `--help` shows.
fn steady_usage(cmd: &mut clap::Command) {
    for sub in cmd.get_subcommands_mut() {
        let usage = sub.render_usage().to_string();
        let usage = usage.trim();
        let usage = usage.strip_prefix("Usage: ").unwrap_or(usage).to_string();
        let taken = std::mem::take(sub);
        *sub = taken.override_usage(usage);
        steady_usage(sub);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn os(v: &[&str]) -> Vec<OsString> {
        v.iter().map(OsString::from).collect()
    }

    #[test]
    fn flags_before_the_subcommand_go_after_its_arguments() {
        assert_eq!(
            global_flags_last(os(&["lasermix", "--json", "info", "R"])),
            os(&["lasermix", "info", "R", "--json"])
        );
        assert_eq!(
            global_flags_last(os(&[
                "lasermix", "--quiet", "--json", "stats", "R", "--", "x"
            ])),
            os(&["lasermix", "stats", "R", "--quiet", "--json", "--", "x"])
        );
        let same = os(&["lasermix", "info", "--json", "R"]);
        assert_eq!(global_flags_last(same.clone()), same);
    }

    #[test]
    fn the_command_is_valid() {
        command().debug_assert();
    }
}
