//! Lateness statistics of a periodic loop: a fixed 1 µs-bucket histogram (no allocation per
//! sample) that gives p50/p99/p99.9/max for a whole session or a window.

/// Histogram of non-negative durations [ns] with 1 µs buckets up to `SPAN_US`; larger values land
/// in the last bucket (and still count for `max`).
#[derive(Clone, Debug)]
pub struct Histogram {
    buckets: Vec<u64>,
    count: u64,
    max_ns: u64,
    sum_ns: u128,
}

const SPAN_US: usize = 50_000;

impl Default for Histogram {
    fn default() -> Self {
        Histogram {
            buckets: vec![0; SPAN_US + 1],
            count: 0,
            max_ns: 0,
            sum_ns: 0,
        }
    }
}

/// Percentiles of a [`Histogram`] [ns] (bucket upper bounds, so within 1 µs above the truth).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Percentiles {
    pub count: u64,
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub max_ns: u64,
    pub mean_ns: f64,
}

impl Histogram {
    pub fn record(&mut self, ns: u64) {
        let b = ((ns / 1000) as usize).min(SPAN_US);
        self.buckets[b] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
        self.sum_ns += ns as u128;
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    /// The smallest bucket bound below which a fraction `q` of the samples lie [ns].
    pub fn quantile(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((q * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (i, n) in self.buckets.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return if i == SPAN_US {
                    self.max_ns
                } else {
                    ((i as u64 + 1) * 1000).min(self.max_ns)
                };
            }
        }
        self.max_ns
    }

    pub fn percentiles(&self) -> Percentiles {
        Percentiles {
            count: self.count,
            p50_ns: self.quantile(0.5),
            p99_ns: self.quantile(0.99),
            p999_ns: self.quantile(0.999),
            max_ns: self.max_ns,
            mean_ns: if self.count == 0 {
                0.0
            } else {
                self.sum_ns as f64 / self.count as f64
            },
        }
    }

    pub fn clear(&mut self) {
        self.buckets.iter_mut().for_each(|b| *b = 0);
        self.count = 0;
        self.max_ns = 0;
        self.sum_ns = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut h = Histogram::default();
        // 1..=1000 µs, one each: p50 = 500 µs, p99 = 990 µs, p99.9 = 999 µs.
        for us in 1..=1000u64 {
            h.record(us * 1000 - 1);
        }
        let p = h.percentiles();
        assert_eq!(p.count, 1000);
        assert_eq!(p.p50_ns, 500_000);
        assert_eq!(p.p99_ns, 990_000);
        assert_eq!(p.p999_ns, 999_000);
        assert_eq!(p.max_ns, 999_999);
    }

    #[test]
    fn values_beyond_the_span_keep_their_max() {
        let mut h = Histogram::default();
        h.record(10);
        h.record(7_000_000_000);
        assert_eq!(h.quantile(1.0), 7_000_000_000);
        assert_eq!(h.quantile(0.5), 1000.min(h.percentiles().max_ns));
        h.clear();
        assert_eq!(h.percentiles(), Percentiles::default());
    }
}
