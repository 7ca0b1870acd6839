//! The command line every binary parses the same way: one line naming the flag for a bad
//! value, exit code 2, and the number parsers the flags share.

use clap::Parser;
use clap::error::ErrorKind;

/// Parses the command line into `T`. Help and version are printed as usual; any error is one
/// line, `NAME: what is wrong`, and exit code 2.
pub fn parse<T: Parser>(name: &str) -> T {
    match T::try_parse() {
        Ok(t) => t,
        Err(e)
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) =>
        {
            e.exit()
        }
        Err(e) => {
            eprintln!("{name}: {}", one_line(&e.render().to_string()));
            std::process::exit(2)
        }
    }
}

/// The first paragraph of a clap error, on one line, without its `error: ` prefix.
fn one_line(text: &str) -> String {
    let words: Vec<&str> = text
        .lines()
        .map(str::trim)
        .take_while(|l| !l.is_empty())
        .collect();
    words.join(" ").trim_start_matches("error: ").to_string()
}

/// Longest wait a flag may ask for [s]: 11.6 days.
pub const MAX_SECONDS: f64 = 1e6;

/// A length of time in seconds: finite, more than 0 and at most [`MAX_SECONDS`].
pub fn seconds(text: &str) -> Result<f64, String> {
    let x: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number of seconds"))?;
    seconds_in_range(x)
}

/// `x` if it is a length of time [`seconds`] accepts.
pub fn seconds_in_range(x: f64) -> Result<f64, String> {
    if !x.is_finite() || x <= 0.0 || x > MAX_SECONDS {
        return Err(format!(
            "must be a finite number of seconds greater than 0 and at most {MAX_SECONDS:e}"
        ));
    }
    Ok(x)
}

/// A relative tolerance: finite, from 0 to 1.
pub fn tolerance(text: &str) -> Result<f64, String> {
    let x: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number"))?;
    if !x.is_finite() || !(0.0..=1.0).contains(&x) {
        return Err("must be a finite number from 0 to 1".to_string());
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_out_of_range_are_refused() {
        for bad in ["nan", "-1", "0", "1e300", "inf", "soon", ""] {
            assert!(seconds(bad).is_err(), "{bad}");
        }
        assert_eq!(seconds("2.5"), Ok(2.5));
        for bad in ["nan", "-1e-9", "1.5", "inf"] {
            assert!(tolerance(bad).is_err(), "{bad}");
        }
        assert_eq!(tolerance("0"), Ok(0.0));
    }

    #[test]
    fn a_clap_error_is_one_line() {
        let text = "error: invalid value 'nan' for '--peer-timeout <SECONDS>': must be\n\nFor more information, try '--help'.\n";
        assert_eq!(
            one_line(text),
            "invalid value 'nan' for '--peer-timeout <SECONDS>': must be"
        );
        let text = "error: the following required arguments were not provided:\n  --config <CONFIG>\n\nUsage: x\n";
        assert_eq!(
            one_line(text),
            "the following required arguments were not provided: --config <CONFIG>"
        );
    }
}
