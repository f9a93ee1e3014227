use super::*;
use rtflight_laws::math::Vec3;
use rtflight_laws::model::sensors::{BaroSample, ImuSample, ImuSet};
use rtflight_ulog::Ulog;
use rtflight_ulog::flight_log::write_definitions;
use rtflight_ulog::topics::Topic;

fn imu(step: u64) -> Sample<ImuSet> {
    Sample::new(
        step,
        step * 1_250_000,
        ImuSet::single(ImuSample {
            gyro: Vec3::new(step as f32, 0.0, 0.0),
            accel: Vec3::new(0.0, 0.0, -9.81),
        }),
    )
}

fn baro(step: u64) -> Sample<BaroSample> {
    Sample::new(
        step,
        step * 1_250_000,
        BaroSample {
            altitude: step as f32,
        },
    )
}

fn log_of(pending: &mut Pending, last: u64, logger: &mut StepLogger) -> Ulog {
    let mut out = Vec::new();
    write_definitions(
        &mut out,
        &definitions(&Config::embedded_default().unwrap(), 0),
    )
    .unwrap();
    pending.log_until(last, logger, &mut out).unwrap();
    Ulog::parse(&out).unwrap()
}

#[test]
fn steps_are_logged_in_step_order_whatever_order_the_topics_arrived_in() {
    let mut pending = Pending::default();
    // The barometer's queue is drained before the IMU's, and runs ahead of it.
    pending.baro.extend([baro(0), baro(2), baro(4)]);
    pending.imu.extend((0..5).map(imu));
    let mut logger = StepLogger::new([0; Topic::ALL.len()]);
    let log = log_of(&mut pending, 3, &mut logger);
    let imu_t = log.topic("sensor_combined").unwrap().timestamps();
    let baro_t = log.topic("vehicle_air_data").unwrap().timestamps();
    assert_eq!(imu_t, vec![0, 1250, 2500, 3750]);
    assert_eq!(baro_t, vec![0, 2500]);
    // Step 4 waits for the next batch.
    assert_eq!(pending.first_step(), Some(4));
    assert_eq!(pending.len(), 2);
    assert_eq!(logger.messages, 6);
}

#[test]
fn a_late_sample_is_logged_with_the_next_batch_at_its_own_time() {
    let mut pending = Pending::default();
    pending.imu.extend((0..3).map(imu));
    let mut logger = StepLogger::new([0; Topic::ALL.len()]);
    let mut out = Vec::new();
    pending.log_until(2, &mut logger, &mut out).unwrap();
    assert!(pending.is_empty());
    pending.baro.push_back(baro(1));
    assert_eq!(pending.log_until(2, &mut logger, &mut out).unwrap(), 1);
    assert!(pending.is_empty());
}

#[test]
fn an_interval_decimates_a_topic_by_its_sample_time() {
    let mut pending = Pending::default();
    pending.imu.extend((0..9).map(imu));
    let mut intervals = [0; Topic::ALL.len()];
    // 1250 µs steps, at most one sample per 5 ms: every fourth.
    intervals[Topic::SensorCombined as usize] = 5_000;
    let mut logger = StepLogger::new(intervals);
    let log = log_of(&mut pending, 8, &mut logger);
    assert_eq!(
        log.topic("sensor_combined").unwrap().timestamps(),
        vec![0, 5000, 10000]
    );
}

#[test]
fn sequence_gaps_count_lost_samples_per_publisher() {
    let mut gaps = SequenceGaps::default();
    for seq in [0, 1, 2, 5, 6] {
        gaps.observe(10, seq);
    }
    assert_eq!(gaps.lost, 2);
    // A restarted publisher numbers from 0 again: no loss.
    gaps.observe(11, 0);
    gaps.observe(11, 1);
    assert_eq!(gaps.lost, 2);
}

#[test]
fn a_full_buffer_drops_without_waiting_and_counts() {
    let buffer = WriteBuffer::new(10);
    assert_eq!(buffer.push(vec![1; 6], false), Push::Queued);
    assert_eq!(buffer.push(vec![2; 6], false), Push::Dropped);
    assert_eq!(buffer.dropped_bytes(), 6);
    assert_eq!(buffer.push(vec![3; 4], false), Push::Queued);
    assert_eq!(buffer.high_water(), 10);
    assert_eq!(buffer.pop(), Some(vec![1; 6]));
    assert_eq!(buffer.pop(), Some(vec![3; 4]));
    buffer.close();
    assert_eq!(buffer.pop(), None);
}

#[test]
fn a_chunk_larger_than_the_buffer_goes_through_once_it_is_empty() {
    let buffer = WriteBuffer::new(4);
    assert_eq!(buffer.push(vec![1; 9], false), Push::Queued);
    assert_eq!(buffer.push(vec![2; 1], false), Push::Dropped);
}

#[test]
fn a_waiting_push_waits_for_the_writer_and_loses_nothing() {
    let buffer = std::sync::Arc::new(WriteBuffer::new(8));
    let writer = {
        let buffer = std::sync::Arc::clone(&buffer);
        std::thread::spawn(move || {
            let mut total = 0;
            while let Some(c) = buffer.pop() {
                total += c.len();
                std::thread::sleep(std::time::Duration::from_micros(200));
                buffer.recycle(c);
            }
            total
        })
    };
    for _ in 0..50 {
        assert_eq!(buffer.push(vec![0; 6], true), Push::Queued);
    }
    buffer.close();
    assert_eq!(writer.join().unwrap(), 300);
    assert_eq!(buffer.dropped_bytes(), 0);
}

#[test]
fn a_dropped_chunk_keeps_its_logged_strings() {
    use rtflight_ulog::flight_log::{write_data, write_text};
    use rtflight_ulog::writer::{Level, Payload};
    let mut chunk = Vec::new();
    let mut payload = Payload::with_capacity(64);
    payload.u64(1).f32s(&[0.0; 6]);
    write_data(&mut chunk, Topic::SensorCombined, &payload).unwrap();
    write_text(&mut chunk, Level::Warning, 5, "Failsafe activated").unwrap();
    write_data(&mut chunk, Topic::SensorCombined, &payload).unwrap();
    let mut kept = Vec::new();
    keep_logged_strings(&chunk, &mut kept);
    let mut expected = Vec::new();
    write_text(&mut expected, Level::Warning, 5, "Failsafe activated").unwrap();
    assert_eq!(kept, expected);
    // A cut message at the end is not kept (chunks hold whole messages; this is defensive).
    let mut kept = Vec::new();
    keep_logged_strings(&expected[..expected.len() - 1], &mut kept);
    assert!(kept.is_empty());
}

/// A file on a disk of `size` bytes: what is written to it is gone from the free space.
struct OnDisk {
    written: std::rc::Rc<std::cell::Cell<u64>>,
}

impl Write for OnDisk {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.written.set(self.written.get() + buf.len() as u64);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

struct Written {
    bytes: u64,
    lost: u64,
    free_reads: usize,
    state: WriterState,
    warnings: Vec<String>,
}

/// `chunks` (their lengths) through `write_out` onto a disk of `size` bytes.
fn write_chunks(size: u64, chunks: &[usize], floor: u64) -> Written {
    let buffer = WriteBuffer::new(1 << 30);
    for (i, &n) in chunks.iter().enumerate() {
        assert_eq!(buffer.push(vec![i as u8; n], false), Push::Queued);
    }
    buffer.close();
    let written = std::rc::Rc::new(std::cell::Cell::new(0u64));
    let mut file = OnDisk {
        written: std::rc::Rc::clone(&written),
    };
    let (state, mut warnings, mut free_reads) = (WriterState::default(), Vec::new(), 0);
    let lost = write_out(
        &buffer,
        &mut file,
        || {
            free_reads += 1;
            Ok(size - written.get())
        },
        floor,
        &state,
        |m| warnings.push(m.to_owned()),
    );
    Written {
        bytes: written.get(),
        lost,
        free_reads,
        state,
        warnings,
    }
}

#[test]
fn the_writer_stops_before_the_disk_falls_below_the_floor_and_counts_the_rest() {
    let mib = 1 << 20;
    // 10 MiB disk, 4 MiB floor: 6 MiB may be written. Chunks of 1.5 MiB: four fit (6 MiB),
    // the fifth would cross the floor.
    let chunk = (3 * mib / 2) as usize;
    let w = write_chunks(10 * mib, &[chunk; 7], 4 * mib);
    assert_eq!(w.bytes, 6 * mib);
    assert_eq!(w.state.file_bytes.load(Ordering::Relaxed), 6 * mib);
    assert_eq!(w.lost, 3 * chunk as u64);
    assert!(w.state.storage_full.load(Ordering::Relaxed));
    assert!(!w.state.write_failed.load(Ordering::Relaxed));
    assert!(w.state.stopped());
    assert_eq!(w.warnings.len(), 1, "{:?}", w.warnings);
    assert!(
        w.warnings[0].contains("4 MiB free, the floor is 4 MiB")
            && w.warnings[0].contains("min_free_mb"),
        "{}",
        w.warnings[0]
    );
}

#[test]
fn free_space_is_read_once_per_mib_not_per_chunk() {
    // 4 MiB in 4 KiB chunks: a read at the start and one after each MiB.
    let w = write_chunks(1 << 40, &[4096; 1024], 64 << 20);
    assert_eq!((w.lost, w.warnings.len()), (0, 0));
    assert!(!w.state.stopped());
    assert_eq!(w.bytes, 4 << 20);
    assert!((4..=5).contains(&w.free_reads), "{} reads", w.free_reads);
}

#[test]
fn a_disk_below_the_floor_from_the_start_gets_nothing() {
    let w = write_chunks(32 << 20, &[100, 100], 64 << 20);
    assert_eq!((w.lost, w.bytes), (200, 0));
    assert!(w.state.storage_full.load(Ordering::Relaxed));
    assert_eq!(w.warnings.len(), 1);
}

#[test]
fn a_failed_write_stops_the_writer_without_calling_the_disk_full() {
    struct Broken;
    impl Write for Broken {
        fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
            Err(std::io::Error::other("EIO"))
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let buffer = WriteBuffer::new(1 << 20);
    for _ in 0..3 {
        buffer.push(vec![0; 10], false);
    }
    buffer.close();
    let state = WriterState::default();
    let mut warnings = Vec::new();
    let lost = write_out(
        &buffer,
        &mut Broken,
        || Ok(1 << 40),
        0,
        &state,
        |m| {
            warnings.push(m.to_owned());
        },
    );
    assert_eq!(lost, 30);
    assert!(state.write_failed.load(Ordering::Relaxed));
    assert!(!state.storage_full.load(Ordering::Relaxed));
    assert_eq!(warnings, ["cannot write: EIO"]);
}

#[test]
fn cpu_load_is_the_busy_share_of_every_cpus_ticks_between_two_reads() {
    let before = CpuTimes::parse("cpu  100 0 50 800 50 0 0 0 0 0\ncpu0 1 2 3 4\n").unwrap();
    assert_eq!(
        before,
        CpuTimes {
            total: 1000,
            idle: 850
        }
    );
    // 200 more ticks, 50 of them idle or waiting: 75 % busy.
    let after = CpuTimes::parse("cpu  200 0 100 840 60 0 0 0 5 0\n").unwrap();
    assert!((after.load_since(before) - 0.75).abs() < 1e-6);
    assert!(
        after.load_since(after).abs() < f32::EPSILON,
        "no ticks, no load"
    );
    assert!(
        before.load_since(after).abs() < f32::EPSILON,
        "a counter that went back is clamped"
    );
    assert!(CpuTimes::parse("intr 1 2 3\n").is_none());
    assert!(CpuTimes::parse("cpu  1 x 3 4\n").is_none());
    // This machine's.
    let here = CpuTimes::parse(&std::fs::read_to_string("/proc/stat").unwrap()).unwrap();
    assert!(here.total > here.idle);
}

#[test]
fn ram_usage_is_what_is_not_available() {
    let m = "MemTotal:       1000 kB\nMemFree:  100 kB\nMemAvailable:    250 kB\n";
    assert!((ram_usage(m).unwrap() - 0.75).abs() < 1e-6);
    assert!(ram_usage("MemTotal: 1000 kB\n").is_none());
    let here = ram_usage(&std::fs::read_to_string("/proc/meminfo").unwrap()).unwrap();
    assert!(here > 0.0 && here < 1.0, "{here}");
}
