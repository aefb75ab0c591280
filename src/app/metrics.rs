//! The service's counters for Prometheus (`GET /metrics` renders them, text format 0.0.4):
//! requests by route and status, measurements ingested and computed, computation latency.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

/// Upper bounds (seconds) of the computation latency histogram buckets.
const LATENCY_BUCKETS_S: [f64; 14] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
];

/// A fixed-bucket histogram.
#[derive(Debug)]
struct Histogram {
    counts: [AtomicU64; LATENCY_BUCKETS_S.len() + 1],
    sum_micros: AtomicU64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            counts: std::array::from_fn(|_| AtomicU64::new(0)),
            sum_micros: AtomicU64::new(0),
        }
    }
}

impl Histogram {
    fn observe(&self, seconds: f64) {
        let i = LATENCY_BUCKETS_S
            .iter()
            .position(|b| seconds <= *b)
            .unwrap_or(LATENCY_BUCKETS_S.len());
        self.counts[i].fetch_add(1, Ordering::Relaxed);
        self.sum_micros
            .fetch_add((seconds * 1e6).max(0.0) as u64, Ordering::Relaxed);
    }

    fn render(&self, out: &mut String, name: &str) {
        let mut cum = 0;
        for (i, b) in LATENCY_BUCKETS_S.iter().enumerate() {
            cum += self.counts[i].load(Ordering::Relaxed);
            let _ = writeln!(out, "{name}_bucket{{le=\"{b}\"}} {cum}");
        }
        cum += self.counts[LATENCY_BUCKETS_S.len()].load(Ordering::Relaxed);
        let _ = writeln!(out, "{name}_bucket{{le=\"+Inf\"}} {cum}");
        let sum = self.sum_micros.load(Ordering::Relaxed) as f64 * 1e-6;
        let _ = writeln!(out, "{name}_sum {sum}");
        let _ = writeln!(out, "{name}_count {cum}");
    }
}

/// The service's counters.
#[derive(Debug, Default)]
pub struct Metrics {
    requests: Mutex<BTreeMap<(String, String, u16), u64>>,
    measurements_ingested: AtomicU64,
    measurements_computed: AtomicU64,
    computations_failed: AtomicU64,
    computation_latency: Histogram,
    request_seq: AtomicU64,
}

impl Metrics {
    /// Counts newly stored measurements.
    pub fn add_ingested(&self, n: u64) {
        self.measurements_ingested.fetch_add(n, Ordering::Relaxed);
    }
    /// Records one measurement's computation (all speeds and directions) and its duration.
    pub fn observe_computation(&self, seconds: f64, ok: bool) {
        self.computation_latency.observe(seconds);
        if ok {
            self.measurements_computed.fetch_add(1, Ordering::Relaxed);
        } else {
            self.computations_failed.fetch_add(1, Ordering::Relaxed);
        }
    }
    /// Counts one answered request by method, route and status.
    pub fn count_request(&self, method: &str, route: &str, status: u16) {
        if let Ok(mut m) = self.requests.lock() {
            *m.entry((method.to_string(), route.to_string(), status))
                .or_insert(0) += 1;
        }
    }
    /// A new request id: this process's instance id and a sequence number.
    pub fn next_request_id(&self) -> String {
        let n = self.request_seq.fetch_add(1, Ordering::Relaxed);
        format!("{}-{n:08x}", instance_id())
    }

    /// Renders every metric in Prometheus text format; `queue` are (kind, status, count)
    /// gauges read from the database at scrape time.
    pub fn render(&self, queue: &[(String, String, i64)]) -> String {
        let mut out = String::new();
        out.push_str(
            "# HELP weldforce_http_requests_total HTTP requests by method, route and status.\n",
        );
        out.push_str("# TYPE weldforce_http_requests_total counter\n");
        if let Ok(m) = self.requests.lock() {
            for ((method, route, status), n) in m.iter() {
                let _ = writeln!(
                    out,
                    "weldforce_http_requests_total{{method=\"{method}\",route=\"{}\",status=\"{status}\"}} {n}",
                    escape(route)
                );
            }
        }
        out.push_str(
            "# HELP weldforce_measurements_ingested_total Measurements newly stored by uploads.\n",
        );
        out.push_str("# TYPE weldforce_measurements_ingested_total counter\n");
        let _ = writeln!(
            out,
            "weldforce_measurements_ingested_total {}",
            self.measurements_ingested.load(Ordering::Relaxed)
        );
        out.push_str("# HELP weldforce_measurements_computed_total Measurements computed by workers (all speeds, both directions).\n");
        out.push_str("# TYPE weldforce_measurements_computed_total counter\n");
        let _ = writeln!(
            out,
            "weldforce_measurements_computed_total {}",
            self.measurements_computed.load(Ordering::Relaxed)
        );
        out.push_str("# HELP weldforce_computations_failed_total Measurement computations that returned an error.\n");
        out.push_str("# TYPE weldforce_computations_failed_total counter\n");
        let _ = writeln!(
            out,
            "weldforce_computations_failed_total {}",
            self.computations_failed.load(Ordering::Relaxed)
        );
        out.push_str("# HELP weldforce_computation_seconds Time to compute one measurement at every speed and direction.\n");
        out.push_str("# TYPE weldforce_computation_seconds histogram\n");
        self.computation_latency
            .render(&mut out, "weldforce_computation_seconds");
        out.push_str("# HELP weldforce_jobs Jobs by status (from the database).\n");
        out.push_str("# TYPE weldforce_jobs gauge\n");
        for (_, status, n) in queue.iter().filter(|q| q.0 == "jobs") {
            let _ = writeln!(out, "weldforce_jobs{{status=\"{status}\"}} {n}");
        }
        out.push_str("# HELP weldforce_tasks Per-measurement tasks of the queue by status (from the database).\n");
        out.push_str("# TYPE weldforce_tasks gauge\n");
        for (_, status, n) in queue.iter().filter(|q| q.0 == "tasks") {
            let _ = writeln!(out, "weldforce_tasks{{status=\"{status}\"}} {n}");
        }
        out
    }
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

/// A random id of this process, prefixing request ids so they are unique across restarts.
pub fn instance_id() -> &'static str {
    static ID: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    ID.get_or_init(|| crate::store::random_hex(4))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_is_cumulative() {
        let m = Metrics::default();
        m.observe_computation(0.0007, true);
        m.observe_computation(0.02, true);
        m.observe_computation(20.0, false);
        m.count_request("GET", "/healthz", 200);
        let text = m.render(&[("jobs".into(), "queued".into(), 3)]);
        assert!(text.contains("weldforce_computation_seconds_bucket{le=\"0.001\"} 1"));
        assert!(text.contains("weldforce_computation_seconds_bucket{le=\"0.025\"} 2"));
        assert!(text.contains("weldforce_computation_seconds_bucket{le=\"+Inf\"} 3"));
        assert!(text.contains("weldforce_measurements_computed_total 2"));
        assert!(text.contains(
            "weldforce_http_requests_total{method=\"GET\",route=\"/healthz\",status=\"200\"} 1"
        ));
        assert!(text.contains("weldforce_jobs{status=\"queued\"} 3"));
    }
}
