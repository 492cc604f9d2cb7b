//! Where and when a measurement ran, and running its commands: every block
//! says its date, its commit, the machine and the exact commands.

use std::process::Command;
use std::time::{SystemTime, UNIX_EPOCH};

use serde_json::Value;

/// The circumstances of one block's run.
pub struct Provenance {
    pub started: String,
    pub commit: String,
    pub machine: String,
    pub load_start: String,
    pub load_end: String,
    pub commands: Vec<String>,
}

impl Provenance {
    /// Taken before the first command runs.
    pub fn start() -> Provenance {
        Provenance {
            started: utc_now(),
            commit: commit(),
            machine: machine(),
            load_start: load_average(),
            load_end: String::new(),
            commands: Vec::new(),
        }
    }

    /// Runs `args` (a cargo command line, from the workspace root), keeps it
    /// for the header and returns its standard output parsed as JSON.
    /// Standard error (cargo's progress) goes to the terminal.
    pub fn run_json(&mut self, args: &[&str]) -> Result<Value, String> {
        let (line, stdout) = self.run_for_stdout(args)?;
        serde_json::from_slice(&stdout).map_err(|e| format!("{line}: output is not JSON: {e}"))
    }

    /// As [`Provenance::run_json`], for a command that prints one JSON value
    /// per line.
    pub fn run_json_lines(&mut self, args: &[&str]) -> Result<Vec<Value>, String> {
        let (line, stdout) = self.run_for_stdout(args)?;
        String::from_utf8_lossy(&stdout)
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| serde_json::from_str(l).map_err(|e| format!("{line}: {l:?} is not JSON: {e}")))
            .collect()
    }

    /// Runs `args`, keeps it for the header when it succeeds: the command
    /// line and its standard output (standard error goes to the terminal).
    fn run_for_stdout(&mut self, args: &[&str]) -> Result<(String, Vec<u8>), String> {
        let line = args.join(" ");
        eprintln!("fastmpc-measure: {line}");
        let output = Command::new(args[0])
            .args(&args[1..])
            .stderr(std::process::Stdio::inherit())
            .output()
            .map_err(|e| format!("{line}: cannot start: {e}"))?;
        if !output.status.success() {
            return Err(format!("{line}: failed ({})", output.status));
        }
        self.commands.push(line.clone());
        Ok((line, output.stdout))
    }

    /// Runs `args` with the environment `envs` (a cargo command line, from
    /// the workspace root) for what it writes, and keeps it for the header.
    pub fn run(&mut self, envs: &[(&str, &str)], args: &[&str]) -> Result<(), String> {
        let shown: Vec<String> = envs.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let line = [shown.join(" "), args.join(" ")]
            .join(" ")
            .trim()
            .to_string();
        eprintln!("fastmpc-measure: {line}");
        let status = Command::new(args[0])
            .args(&args[1..])
            .envs(envs.iter().copied())
            .status()
            .map_err(|e| format!("{line}: cannot start: {e}"))?;
        if !status.success() {
            return Err(format!("{line}: failed ({status})"));
        }
        self.commands.push(line);
        Ok(())
    }

    /// The header of a block: date, commit, machine, load, then the commands.
    pub fn header(&mut self) -> String {
        self.load_end = load_average();
        let mut out = format!(
            "Generated {} from commit {} on {}, load average {} at the start and {} at the end, by\n\n```sh\n",
            self.started, self.commit, self.machine, self.load_start, self.load_end
        );
        for command in &self.commands {
            out.push_str(command);
            out.push('\n');
        }
        out.push_str("```\n");
        out
    }
}

/// `git rev-parse --short HEAD`, marked when files other than the
/// documentation (`docs/`, `README.md`) differ from it: editing the text
/// around the tables does not change what was measured.
fn commit() -> String {
    let git = |args: &[&str]| {
        Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let Some(head) = git(&["rev-parse", "--short", "HEAD"]) else {
        return "unknown (not a git checkout)".into();
    };
    match git(&[
        "status",
        "--porcelain",
        "--untracked-files=no",
        "--",
        ".",
        ":!docs",
        ":!README.md",
    ]) {
        Some(changes) if changes.is_empty() => format!("`{head}`"),
        _ => format!("`{head}` with uncommitted changes besides the documentation"),
    }
}

/// The CPU's model name and the cores this process may use.
fn machine() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "an unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("`{model}` ({cores} cores)")
}

/// The one-minute load average, or `?` where /proc has none.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

/// Now, as `2026-12-21 13:45 UTC`.
fn utc_now() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rest) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02} UTC",
        rest / 3600,
        rest % 3600 / 60
    )
}

/// The proleptic Gregorian date of a day count since 1970-01-01 (Howard
/// Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

#[cfg(test)]
mod tests {
    use super::civil_from_days;

    #[test]
    fn dates_match_the_calendar() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        // 2000-02-29, a leap day of a century year, is day 11 016.
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        // `date -d 2026-12-21 +%s` / 86400 = 20 808.
        assert_eq!(civil_from_days(20_808), (2026, 12, 21));
    }
}
