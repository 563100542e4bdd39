//! Negative numbers as option values, in every spelling.
//!
//! clap takes `--floor -5` as a value only where an option allows negative numbers, and even then not
//! `-1e-3`, `-.5` or a comma list such as `--face-rect -5,0,10,10`: those become "unexpected
//! argument", and the user never sees the range check that would have told them what is wrong. Before
//! clap parses, [`join`] rewrites `--name VALUE` as `--name=VALUE` when `--name` is an option of the
//! command being parsed that takes a value and VALUE is a minus sign followed by a digit or by a
//! point and a digit. Only such tokens are joined, so `--floor --ceiling 600` still says that
//! `--floor` lacks its value, and no flag is ever swallowed.

use std::ffi::OsString;

use clap::Command;

/// `args` (program name first) with every `--option -<number>` pair joined as `--option=-<number>`,
/// following the subcommands of `root` as they appear. Everything after `--` is left alone.
pub fn join(root: &Command, args: impl IntoIterator<Item = OsString>) -> Vec<OsString> {
    let args: Vec<OsString> = args.into_iter().collect();
    let mut out = Vec::with_capacity(args.len());
    let mut cmd = root;
    let mut i = 0;
    if let Some(program) = args.first() {
        out.push(program.clone());
        i = 1;
    }
    while i < args.len() {
        let tok = &args[i];
        let Some(s) = tok.to_str() else {
            out.push(tok.clone());
            i += 1;
            continue;
        };
        if s == "--" {
            out.extend(args[i..].iter().cloned());
            break;
        }
        if let Some(name) = s.strip_prefix("--") {
            let takes_value = !name.contains('=')
                && cmd.get_arguments().any(|a| {
                    a.get_action().takes_values()
                        && (a.get_long() == Some(name)
                            || a.get_all_aliases().is_some_and(|al| al.contains(&name)))
                });
            if let Some(next) = args.get(i + 1).and_then(|n| n.to_str())
                && takes_value
                && looks_negative(next)
            {
                out.push(format!("--{name}={next}").into());
                i += 2;
                continue;
            }
        } else if !s.starts_with('-')
            && let Some(sub) = cmd.find_subcommand(s)
        {
            cmd = sub;
        }
        out.push(tok.clone());
        i += 1;
    }
    out
}

/// `-` then a digit, or `-.` then a digit: `-5`, `-1e-3`, `-.5`, `-5,0,10,10`.
fn looks_negative(s: &str) -> bool {
    let b = s.as_bytes();
    match b {
        [b'-', d, ..] if d.is_ascii_digit() => true,
        [b'-', b'.', d, ..] => d.is_ascii_digit(),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{Arg, ArgAction};

    fn cli() -> Command {
        Command::new("hg")
            .subcommand(
                Command::new("pitch")
                    .arg(Arg::new("floor").long("floor"))
                    .arg(Arg::new("ceiling").long("ceiling").alias("top"))
                    .arg(Arg::new("json").long("json").action(ArgAction::SetTrue))
                    .arg(Arg::new("wav").long("wav")),
            )
            .subcommand(
                Command::new("corpus")
                    .subcommand(Command::new("synth").arg(Arg::new("rect").long("rect"))),
            )
    }

    fn joined(args: &[&str]) -> Vec<String> {
        join(&cli(), args.iter().map(OsString::from))
            .into_iter()
            .map(|s| s.into_string().unwrap())
            .collect()
    }

    #[test]
    fn negative_values_are_joined_to_their_option() {
        assert_eq!(
            joined(&["hg", "pitch", "--floor", "-1e-3", "--top", "-.5", "--json"]),
            ["hg", "pitch", "--floor=-1e-3", "--top=-.5", "--json"]
        );
        assert_eq!(
            joined(&["hg", "corpus", "synth", "--rect", "-5,0,10,10"]),
            ["hg", "corpus", "synth", "--rect=-5,0,10,10"]
        );
    }

    #[test]
    fn everything_else_is_left_alone() {
        for args in [
            // An option followed by another option keeps clap's "needs a value" error.
            &["hg", "pitch", "--floor", "--ceiling", "600"][..],
            // A flag takes no value, so a number after it stays a (wrong) positional.
            &["hg", "pitch", "--json", "-5"],
            // Not numbers, already joined, after `--`, or an option of another subcommand.
            &["hg", "pitch", "--wav", "-x.wav", "--floor=-5"],
            &["hg", "pitch", "--", "--floor", "-5"],
            &["hg", "corpus", "--rect", "-5,0,10,10"],
            &["hg", "pitch", "--floor", "-", "--floor", "-.x"],
        ] {
            assert_eq!(joined(args), args, "{args:?}");
        }
    }

    /// On the real command line: the spellings clap refused reach the range checks.
    #[test]
    fn the_real_cli_parses_the_joined_forms() {
        use clap::CommandFactory;
        #[derive(clap::Parser)]
        struct T {
            #[arg(long)]
            step: f64,
            #[arg(long, value_delimiter = ',')]
            rect: Vec<i32>,
        }
        let cmd = T::command();
        let raw = ["t", "--step", "-1e-3", "--rect", "-5,0,10,10"].map(OsString::from);
        assert!(cmd.clone().try_get_matches_from(raw.clone()).is_err());
        let args = join(&cmd, raw);
        let m = cmd.try_get_matches_from(args).unwrap();
        assert_eq!(m.get_one::<f64>("step"), Some(&-1e-3));
        let rect: Vec<i32> = m.get_many::<i32>("rect").unwrap().copied().collect();
        assert_eq!(rect, [-5, 0, 10, 10]);
    }
}
