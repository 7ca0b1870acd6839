//! The machine a bench ran on: what the table's numbers mean depends on it.

use serde::Serialize;

/// CPU, cores, kernel and how busy the machine was.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// `model name` of `/proc/cpuinfo`.
    pub cpu: String,
    /// Cores this process may run on.
    pub cores: usize,
    /// `uname -r`.
    pub kernel: String,
    /// Load average (1, 5, 15 min) when the bench started.
    pub load_at_start: [f64; 3],
}

impl Machine {
    pub fn describe() -> Self {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map(|s| s.trim().to_string())
            .unwrap_or_else(|_| "unknown".into());
        Self {
            cpu,
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            kernel,
            load_at_start: load(),
        }
    }

    /// One line: `AMD EPYC, 2 cores, Linux 6.1.0; load 0.52 / 0.61 / 0.70 at start`.
    pub fn line(&self) -> String {
        let [a, b, c] = self.load_at_start;
        format!(
            "{}, {} cores, Linux {}; load average {a:.2} / {b:.2} / {c:.2} at start",
            self.cpu, self.cores, self.kernel
        )
    }
}

/// The load average now (1, 5, 15 min); zeros where `/proc/loadavg` cannot be read.
pub fn load() -> [f64; 3] {
    let text = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut xs = text.split_whitespace().map(|x| x.parse().unwrap_or(0.0));
    [(); 3].map(|_| xs.next().unwrap_or(0.0))
}
