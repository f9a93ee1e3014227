//! Latency reports: the cyclictest-style table, the JSON summary, HdrHistogram interval logs
//! (`.hlog`, one per process, one tagged histogram per metric and interval, readable by
//! HdrHistogram's standard log readers) and SVG plots of the latency percentile distributions
//! and of the jitter over time.

use crate::error::OutputError;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::V2Serializer;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use rtflight_laws::schedule::Role;
use rtflight_runtime::telemetry::{Telemetry, decode};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Percentile summary of one histogram [µs].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Minimum.
    pub min: f64,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl Percentiles {
    /// Of `h` (values in ns).
    pub fn of(h: &Histogram<u64>) -> Self {
        let us = |v: u64| v as f64 / 1e3;
        if h.is_empty() {
            return Self {
                count: 0,
                min: 0.0,
                p50: 0.0,
                p90: 0.0,
                p99: 0.0,
                p999: 0.0,
                max: 0.0,
                mean: 0.0,
            };
        }
        Self {
            count: h.len(),
            min: us(h.min()),
            p50: us(h.value_at_quantile(0.5)),
            p90: us(h.value_at_quantile(0.9)),
            p99: us(h.value_at_quantile(0.99)),
            p999: us(h.value_at_quantile(0.999)),
            max: us(h.max()),
            mean: h.mean() / 1e3,
        }
    }

    /// As a JSON object.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "count": self.count, "min_us": self.min, "p50_us": self.p50, "p90_us": self.p90,
            "p99_us": self.p99, "p99_9_us": self.p999, "max_us": self.max, "mean_us": self.mean,
        })
    }
}

/// Points of a process's jitter-over-time series kept: two hours at a snapshot a second. A
/// launcher that runs for days (a service) keeps the latest hour or two, not all of them.
pub const JITTER_KEPT: usize = 7200;
/// Decoding errors kept (a snapshot a second from a broken process would grow without end).
const ERRORS_KEPT: usize = 100;

/// Collects snapshots while the stack runs: keeps the latest per process and, with a report
/// directory, appends each interval (snapshot − previous snapshot) to the process's `.hlog`.
pub struct Collector {
    dir: Option<PathBuf>,
    latest: Vec<Option<Telemetry>>,
    last_time: Vec<Duration>,
    /// Per process: (interval end [s], p99 late jitter [µs]) for the jitter-over-time plot.
    pub jitter_series: Vec<Vec<(f64, f64)>>,
    serializer: V2Serializer,
    errors: Vec<String>,
}

impl Collector {
    /// A collector writing into `dir` (created) when given.
    pub fn new(dir: Option<&Path>) -> Result<Self, OutputError> {
        if let Some(d) = dir {
            std::fs::create_dir_all(d).map_err(OutputError::create(d))?;
            for role in Role::ALL {
                let path = d.join(format!("{}.hlog", role.name()));
                let mut f = std::fs::File::create(&path).map_err(OutputError::create(&path))?;
                writeln!(f, "#[rtflight {} histograms, values in ns, tags = metric names]", role.name())
                    .and_then(|_| writeln!(f, "\"StartTimestamp\",\"Interval_Length\",\"Interval_Max\",\"Interval_Compressed_Histogram\""))
                    .map_err(OutputError::io(&path))?;
            }
        }
        Ok(Self {
            dir: dir.map(Path::to_path_buf),
            latest: Role::ALL.iter().map(|_| None).collect(),
            last_time: Role::ALL.iter().map(|_| Duration::ZERO).collect(),
            jitter_series: Role::ALL.iter().map(|_| Vec::new()).collect(),
            serializer: V2Serializer::new(),
            errors: Vec::new(),
        })
    }

    /// Takes a snapshot `bytes` received at `elapsed` since the start.
    pub fn add(&mut self, bytes: &[u8], elapsed: Duration) {
        let snapshot = match decode(bytes) {
            Ok(t) => t,
            Err(e) => {
                if self.errors.len() < ERRORS_KEPT {
                    self.errors.push(e.to_string());
                }
                return;
            }
        };
        let i = snapshot.role as usize;
        let start = self.last_time[i];
        let interval: Vec<(String, Histogram<u64>)> = snapshot
            .histograms
            .iter()
            .map(|(name, h)| {
                let mut d = h.clone();
                if let Some(prev) = self.latest[i].as_ref().and_then(|p| p.get(name)) {
                    let _ = d.subtract(prev);
                }
                (name.clone(), d)
            })
            .collect();
        if let Some((_, late)) = interval.iter().find(|(n, _)| n == "jitter.late")
            && !late.is_empty()
        {
            let series = &mut self.jitter_series[i];
            if series.len() >= JITTER_KEPT {
                series.drain(..JITTER_KEPT / 2);
            }
            series.push((
                elapsed.as_secs_f64(),
                late.value_at_quantile(0.99) as f64 / 1e3,
            ));
        }
        if let Some(dir) = &self.dir {
            let path = dir.join(format!("{}.hlog", snapshot.role.name()));
            if let Err(e) = append_intervals(
                &path,
                &interval,
                start,
                elapsed.saturating_sub(start),
                &mut self.serializer,
            ) && self.errors.len() < ERRORS_KEPT
            {
                self.errors.push(e.to_string());
            }
        }
        self.last_time[i] = elapsed;
        self.latest[i] = Some(snapshot);
    }

    /// The latest snapshot of every process that sent one.
    pub fn latest(&self) -> impl Iterator<Item = &Telemetry> {
        self.latest.iter().flatten()
    }

    /// When the latest snapshot of `role` arrived (elapsed since the start), if any did.
    pub fn received_at(&self, role: Role) -> Option<Duration> {
        self.latest[role as usize]
            .as_ref()
            .map(|_| self.last_time[role as usize])
    }

    /// The latest snapshot of `role`.
    pub fn of(&self, role: Role) -> Option<&Telemetry> {
        self.latest[role as usize].as_ref()
    }

    /// Problems met (decode or write errors).
    pub fn errors(&self) -> &[String] {
        &self.errors
    }
}

fn append_intervals(
    path: &Path,
    interval: &[(String, Histogram<u64>)],
    start: Duration,
    duration: Duration,
    serializer: &mut V2Serializer,
) -> Result<(), OutputError> {
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(OutputError::io(path))?;
    let mut w = IntervalLogWriterBuilder::new()
        .begin_log_with(&mut f, serializer)
        .map_err(OutputError::io(path))?;
    for (name, h) in interval {
        let tag = Tag::new(name);
        w.write_histogram(h, start, duration, tag)
            .map_err(OutputError::plot(path))?;
    }
    Ok(())
}

/// The rows of the table: (process, metric, percentiles, overruns).
pub fn rows(collector: &Collector) -> Vec<(Role, String, Percentiles, u64)> {
    let mut rows = Vec::new();
    for t in collector.latest() {
        for (name, h) in &t.histograms {
            if h.is_empty() || name.starts_with("e2e.") {
                continue;
            }
            rows.push((
                t.role,
                name.clone(),
                Percentiles::of(h),
                if name == "compute" { t.overruns } else { 0 },
            ));
        }
    }
    rows
}

/// The cyclictest-style table, then the end-to-end chain with its breakdown.
pub fn table(collector: &Collector) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<10} {:<26} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "process",
        "loop/metric [µs]",
        "count",
        "min",
        "p50",
        "p90",
        "p99",
        "p99.9",
        "max",
        "overruns"
    );
    for (role, name, p, overruns) in rows(collector) {
        let _ = writeln!(
            out,
            "{:<10} {:<26} {:>9} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>8}",
            role.name(),
            name,
            p.count,
            p.min,
            p.p50,
            p.p90,
            p.p99,
            p.p999,
            p.max,
            if name == "compute" {
                overruns.to_string()
            } else {
                String::new()
            }
        );
    }
    if let Some(t) = collector.of(Role::Actuator) {
        let _ = writeln!(
            out,
            "end to end, IMU sample → actuator output, and its breakdown [µs]:"
        );
        for name in rtflight_runtime::telemetry::CHAIN_METRICS {
            if let Some(h) = t.get(name) {
                let p = Percentiles::of(h);
                let _ = writeln!(
                    out,
                    "  {:<34} {:>9} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
                    name, p.count, p.min, p.p50, p.p90, p.p99, p.p999, p.max
                );
            }
        }
    }
    for t in collector.latest() {
        if t.missed_deadlines + t.stale_inputs + t.overruns + t.failed_sends + t.dropped_rows > 0 {
            let mut line = format!(
                "{}: {} overruns, {} missed deadlines, {} stale inputs",
                t.role.name(),
                t.overruns,
                t.missed_deadlines,
                t.stale_inputs
            );
            if t.failed_sends > 0 {
                line.push_str(&format!(", {} samples not published", t.failed_sends));
            }
            if t.dropped_rows > 0 {
                line.push_str(&format!(", {} trajectory rows dropped", t.dropped_rows));
            }
            let _ = writeln!(out, "{line}");
        }
    }
    out
}

/// The latency part of the JSON summary.
pub fn to_json(collector: &Collector) -> serde_json::Value {
    let mut processes = serde_json::Map::new();
    for t in collector.latest() {
        let metrics: serde_json::Map<String, serde_json::Value> = t
            .histograms
            .iter()
            .filter(|(_, h)| !h.is_empty())
            .map(|(n, h)| (n.clone(), Percentiles::of(h).to_json()))
            .collect();
        processes.insert(
            t.role.name().to_owned(),
            serde_json::json!({
                "steps": t.steps, "overruns": t.overruns, "missed_deadlines": t.missed_deadlines,
                "stale_inputs": t.stale_inputs, "failed_sends": t.failed_sends,
                "dropped_trajectory_rows": t.dropped_rows, "metrics": metrics,
            }),
        );
    }
    let chain: serde_json::Map<String, serde_json::Value> = collector
        .of(Role::Actuator)
        .map(|t| {
            rtflight_runtime::telemetry::CHAIN_METRICS
                .iter()
                .filter_map(|n| {
                    t.get(n)
                        .map(|h| ((*n).to_owned(), Percentiles::of(h).to_json()))
                })
                .collect()
        })
        .unwrap_or_default();
    serde_json::json!({ "processes": processes, "end_to_end": chain })
}

/// Writes `summary.json`, `latency_percentiles.svg` and `jitter_over_time.svg` into `dir`.
pub fn write_files(
    dir: &Path,
    collector: &Collector,
    flight: &serde_json::Value,
) -> Result<(), OutputError> {
    let summary = serde_json::json!({ "flight": flight, "latency": to_json(collector) });
    let path = dir.join("summary.json");
    std::fs::write(&path, format!("{summary:#}\n")).map_err(OutputError::io(&path))?;
    plot_percentiles(&dir.join("latency_percentiles.svg"), collector)?;
    plot_jitter(&dir.join("jitter_over_time.svg"), collector)?;
    Ok(())
}

const COLORS: [plotters::style::RGBColor; 8] = [
    plotters::style::RGBColor(31, 119, 180),
    plotters::style::RGBColor(255, 127, 14),
    plotters::style::RGBColor(44, 160, 44),
    plotters::style::RGBColor(214, 39, 40),
    plotters::style::RGBColor(148, 103, 189),
    plotters::style::RGBColor(140, 86, 75),
    plotters::style::RGBColor(227, 119, 194),
    plotters::style::RGBColor(127, 127, 127),
];

fn plot_percentiles(path: &Path, collector: &Collector) -> Result<(), OutputError> {
    use plotters::prelude::*;
    let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    let mut add = |label: String, h: &Histogram<u64>| {
        if h.is_empty() {
            return;
        }
        // x = 1/(1−q): 10 = p90, 100 = p99, 1000 = p99.9.
        let points: Vec<(f64, f64)> = (0..=40)
            .map(|i| {
                let x = 10f64.powf(f64::from(i) / 10.0);
                let q = 1.0 - 1.0 / x;
                (x, (h.value_at_quantile(q) as f64 / 1e3).max(0.1))
            })
            .collect();
        series.push((label, points));
    };
    if let Some(t) = collector.of(Role::Actuator) {
        for n in rtflight_runtime::telemetry::CHAIN_METRICS {
            if let Some(h) = t.get(n) {
                add(n.to_owned(), h);
            }
        }
    }
    if let Some(h) = collector.of(Role::Plant).and_then(|t| t.get("jitter.late")) {
        add("plant timer lateness".to_owned(), h);
    }
    if let Some(h) = collector.of(Role::Attitude).and_then(|t| t.get("compute")) {
        add("attitude compute".to_owned(), h);
    }
    let y_max = series
        .iter()
        .flat_map(|(_, p)| p.iter().map(|(_, y)| *y))
        .fold(1.0, f64::max)
        * 2.0;
    let root = SVGBackend::new(path, (1000, 640)).into_drawing_area();
    let err = |e: &dyn std::fmt::Debug| OutputError::Plot {
        path: path.to_path_buf(),
        detail: format!("{e:?}"),
    };
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Latency by percentile (x: 1/(1-q); 10 = p90, 100 = p99, 1000 = p99.9)",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((1f64..10_000f64).log_scale(), (0.1f64..y_max).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("1 / (1 - percentile)")
        .y_desc("latency [µs]")
        .draw()
        .map_err(|e| err(&e))?;
    draw_lines(&mut chart, series, path)?;
    root.present().map_err(|e| err(&e))
}

fn plot_jitter(path: &Path, collector: &Collector) -> Result<(), OutputError> {
    use plotters::prelude::*;
    let series: Vec<(Role, &Vec<(f64, f64)>)> = Role::ALL
        .iter()
        .map(|r| (*r, &collector.jitter_series[*r as usize]))
        .filter(|(_, s)| !s.is_empty())
        .collect();
    let x_max = series
        .iter()
        .flat_map(|(_, s)| s.iter().map(|(x, _)| *x))
        .fold(1.0, f64::max);
    let y_max = series
        .iter()
        .flat_map(|(_, s)| s.iter().map(|(_, y)| *y))
        .fold(1.0, f64::max)
        * 1.2;
    let root = SVGBackend::new(path, (1000, 640)).into_drawing_area();
    let err = |e: &dyn std::fmt::Debug| OutputError::Plot {
        path: path.to_path_buf(),
        detail: format!("{e:?}"),
    };
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Loop period jitter over time: p99 lateness per 1 s interval",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..x_max, 0f64..y_max)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc("p99 late jitter [µs]")
        .draw()
        .map_err(|e| err(&e))?;
    let named: Vec<(String, Vec<(f64, f64)>)> = series
        .into_iter()
        .map(|(r, s)| (r.name().to_owned(), s.clone()))
        .collect();
    draw_lines(&mut chart, named, path)?;
    root.present().map_err(|e| err(&e))
}

/// Draws `series` as coloured lines with a legend (the part both plots share).
pub(crate) fn draw_lines<'a, 'b, X, Y>(
    chart: &mut plotters::chart::ChartContext<
        'a,
        plotters::backend::SVGBackend<'b>,
        plotters::coord::cartesian::Cartesian2d<X, Y>,
    >,
    series: Vec<(String, Vec<(f64, f64)>)>,
    path: &Path,
) -> Result<(), OutputError>
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    'b: 'a,
{
    use plotters::prelude::*;
    for (i, (label, points)) in series.into_iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(2)))
            .map_err(OutputError::plot(path))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(OutputError::plot(path))
}

/// A line chart of `series` (label, points) written to `path` as SVG, with axes fitted to
/// the data: what `rtflight log plot` draws.
pub fn line_chart(
    path: &Path,
    caption: &str,
    x_desc: &str,
    y_desc: &str,
    series: Vec<(String, Vec<(f64, f64)>)>,
) -> Result<(), OutputError> {
    use plotters::prelude::*;
    let finite = |v: f64| v.is_finite();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in series.iter().flat_map(|(_, p)| p.iter()) {
        if finite(*x) && finite(*y) {
            x0 = x0.min(*x);
            x1 = x1.max(*x);
            y0 = y0.min(*y);
            y1 = y1.max(*y);
        }
    }
    if x0 > x1 {
        return Err(OutputError::NothingToPlot {
            path: path.to_path_buf(),
        });
    }
    let pad = ((y1 - y0) * 0.05).max(1e-3);
    let (x1, y0, y1) = (x1.max(x0 + 1e-3), y0 - pad, y1 + pad);
    let root = SVGBackend::new(path, (1100, 600)).into_drawing_area();
    let err = |e: &dyn std::fmt::Debug| OutputError::Plot {
        path: path.to_path_buf(),
        detail: format!("{e:?}"),
    };
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()
        .map_err(|e| err(&e))?;
    let series = series
        .into_iter()
        .map(|(l, p)| {
            (
                l,
                p.into_iter()
                    .filter(|(x, y)| finite(*x) && finite(*y))
                    .collect(),
            )
        })
        .collect();
    draw_lines(&mut chart, series, path)?;
    root.present().map_err(|e| err(&e))
}

/// A labelled set of short strokes, each from one point to another.
pub type Ticks = (String, Vec<[(f64, f64); 2]>);

/// A map-like chart written to `path` as SVG: `paths` (label, points) as lines and `ticks`
/// (label, segments) as short strokes — headings or lines of sight along a path — on equal
/// x and y scales, so that directions look as they are. What `rtflight compare` draws for
/// the seed paper's Fig. 15.
pub fn xy_chart(
    path: &Path,
    caption: &str,
    x_desc: &str,
    y_desc: &str,
    paths: Vec<(String, Vec<(f64, f64)>)>,
    ticks: Vec<Ticks>,
) -> Result<(), OutputError> {
    use plotters::prelude::*;
    let points = paths
        .iter()
        .flat_map(|(_, p)| p.iter().copied())
        .chain(ticks.iter().flat_map(|(_, t)| t.iter().flatten().copied()))
        .filter(|(x, y)| x.is_finite() && y.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in points {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        return Err(OutputError::NothingToPlot {
            path: path.to_path_buf(),
        });
    }
    // One span for both axes, centred on the data, with a margin.
    let span = (x1 - x0).max(y1 - y0).max(1e-3) * 1.1;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (xr, yr) = (
        cx - span / 2.0..cx + span / 2.0,
        cy - span / 2.0..cy + span / 2.0,
    );
    let root = SVGBackend::new(path, (760, 720)).into_drawing_area();
    let err = |e: &dyn std::fmt::Debug| OutputError::Plot {
        path: path.to_path_buf(),
        detail: format!("{e:?}"),
    };
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(xr, yr)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()
        .map_err(|e| err(&e))?;
    // The ticks first, in the colours after the paths'; `draw_lines` then draws the paths
    // and one legend of everything.
    let n = paths.len();
    for (i, (label, segments)) in ticks.into_iter().enumerate() {
        let color = COLORS[(n + i) % COLORS.len()];
        chart
            .draw_series(
                segments
                    .into_iter()
                    .map(move |s| PathElement::new(s.to_vec(), color.stroke_width(1))),
            )
            .map_err(|e| err(&e))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    draw_lines(&mut chart, paths, path)?;
    root.present().map_err(|e| err(&e))
}

#[cfg(test)]
mod bounded_tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    #[test]
    fn a_long_run_keeps_the_latest_jitter_points_and_a_bounded_error_list() {
        let mut c = Collector::new(None).unwrap();
        let mut m = rtflight_runtime::telemetry::LoopMetrics::new(1_250_000, &[], false, false);
        let mut serializer = V2Serializer::new();
        let mut bytes = Vec::new();
        let n = JITTER_KEPT + JITTER_KEPT / 2 + 10;
        for k in 0..n as u64 {
            // A late wake-up each second: every snapshot's interval has one.
            m.record_wake(k * 1_000_000_000, k * 1_000_000_000 + 10_000 + k);
            m.encode(Role::Mixer, &mut serializer, &mut bytes).unwrap();
            c.add(&bytes, Duration::from_secs(k));
            c.add(b"not a snapshot", Duration::from_secs(k));
        }
        let series = &c.jitter_series[Role::Mixer as usize];
        assert!(series.len() <= JITTER_KEPT, "{}", series.len());
        assert!(series.len() >= JITTER_KEPT / 2);
        // The newest point is the last second's.
        assert!((series.last().unwrap().0 - (n - 1) as f64).abs() < 1e-9);
        assert_eq!(c.errors.len(), ERRORS_KEPT);
    }
}
