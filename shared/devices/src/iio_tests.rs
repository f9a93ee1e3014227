//! Scan types and layouts by the kernel's rules, and the reader against the stand-in tree.

#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    reason = "a test fails by panicking: an unwrap is its assertion; values copied unchanged compare exactly"
)]

use super::*;
use crate::iio_standin::{ACCEL_SCALE, GYRO_SCALE, StandinTree};

#[test]
fn scan_types_parse_as_the_kernel_writes_them() {
    let t = ScanType::parse("le:s16/16>>0").unwrap();
    assert_eq!(
        t,
        ScanType {
            big_endian: false,
            signed: true,
            bits: 16,
            storage_bits: 16,
            shift: 0,
            repeat: 1
        }
    );
    let t = ScanType::parse("be:u12/16>>4").unwrap();
    assert!(t.big_endian && !t.signed && t.bits == 12 && t.shift == 4);
    assert_eq!(ScanType::parse("le:s16/16X3>>0").unwrap().repeat, 3);
    for bad in [
        "",
        "le:s16",
        "xe:s16/16>>0",
        "le:f16/16>>0",
        "le:s20/16>>0",
        "le:s16/12>>0",
        "le:s16/16>>4",
    ] {
        assert_eq!(ScanType::parse(bad), None, "{bad}");
    }
}

#[test]
fn values_honour_endianness_sign_bits_and_shift() {
    let s16le = ScanType::parse("le:s16/16>>0").unwrap();
    assert_eq!(s16le.value(&[0xFE, 0xFF]), -2);
    let s16be = ScanType::parse("be:s16/16>>0").unwrap();
    assert_eq!(s16be.value(&[0xFF, 0xFE]), -2);
    assert_eq!(s16be.value(&[0x7F, 0xFF]), 32767);
    // A 12-bit signed value left-justified in 16 bits (BMA/ADXL style).
    let s12 = ScanType::parse("le:s12/16>>4").unwrap();
    assert_eq!(s12.value(&(-5i16 << 4).to_le_bytes()), -5);
    let u24 = ScanType::parse("le:u24/32>>0").unwrap();
    assert_eq!(u24.value(&[0x01, 0x02, 0x03, 0xFF]), 0x03_0201);
    let s64 = ScanType::parse("le:s64/64>>0").unwrap();
    assert_eq!(s64.value(&(-7i64).to_le_bytes()), -7);
}

#[test]
fn layouts_align_each_element_to_its_size_and_pad_the_scan() {
    // buffers.rst: an s16 then an s64 timestamp: the timestamp starts at 8, the scan is 16.
    let s16 = ScanType::parse("le:s16/16>>0").unwrap();
    let s32 = ScanType::parse("le:s32/32>>0").unwrap();
    let s64 = ScanType::parse("le:s64/64>>0").unwrap();
    let l = ScanLayout::new(&[(0, s16), (1, s64)]);
    assert_eq!((l.channels[0].0, l.channels[1].0, l.scan_bytes), (0, 8, 16));
    // Given out of index order: offsets follow the index.
    let l = ScanLayout::new(&[(2, s16), (0, s16), (1, s32)]);
    assert_eq!(
        (
            l.channels[1].0,
            l.channels[2].0,
            l.channels[0].0,
            l.scan_bytes
        ),
        (0, 4, 8, 12)
    );
    // Six s16 and a timestamp: 12 bytes, then 8-aligned → 16..24.
    let mut six: Vec<(u32, ScanType)> = (0..6).map(|i| (i, s16)).collect();
    six.push((6, s64));
    let l = ScanLayout::new(&six);
    assert_eq!((l.channels[6].0, l.scan_bytes), (16, 24));
    // A repeated element takes its room.
    let rep = ScanType::parse("le:s16/16X3>>0").unwrap();
    let l = ScanLayout::new(&[(0, rep), (1, s32)]);
    assert_eq!((l.channels[1].0, l.scan_bytes), (8, 12));
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rtflight-iio-{tag}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

#[test]
fn the_reader_sets_the_device_up_and_reads_scans_from_the_stand_in_whole_or_split() {
    let root = scratch("read");
    let (sysfs, dev) = (root.join("sys"), root.join("dev"));
    let mut tree =
        StandinTree::create(&sysfs, &dev, ["mpu9250", "ms5611", "ak8963"], 800, 3).unwrap();
    // Nothing is written before the buffer is on.
    tree.write_imu([0.0; 3], [0.0; 3], 1);
    assert_eq!((tree.written, tree.dropped), (0, 1));
    let device = find_device(&sysfs, "mpu9250").unwrap();
    let mut imu = BufferedImu::open(&device, &dev, "").unwrap();
    assert_eq!(imu.sampling_hz, Some(800.0));
    assert_eq!(
        imu.scan_bytes(),
        24,
        "temperature disabled: 12 bytes, timestamp at 16"
    );
    assert_eq!(
        read_attribute(&device.join("current_timestamp_clock")).unwrap(),
        "monotonic"
    );
    assert_eq!(
        read_attribute(&device.join("scan_elements/in_temp_en")).unwrap(),
        "0"
    );
    let mut got = Vec::new();
    for k in 0..30i64 {
        let accel = [0.1 * k as f64, -0.2, -9.81];
        let gyro = [0.01, -0.02 * k as f64, 0.5];
        tree.write_imu(accel, gyro, 1_000_000 * (k + 1));
        imu.read(50, |s| got.push(s)).unwrap();
    }
    // Drain what a split write left for later.
    imu.read(50, |s| got.push(s)).unwrap();
    assert_eq!(got.len(), 30);
    assert!(tree.split_writes >= 9);
    for (k, s) in got.iter().enumerate() {
        assert_eq!(s.timestamp_ns, 1_000_000 * (k as i64 + 1));
        assert!((s.accel[0] - 0.1 * k as f64).abs() <= ACCEL_SCALE);
        assert!((s.accel[2] + 9.81).abs() <= ACCEL_SCALE);
        assert!((s.gyro[1] + 0.02 * k as f64).abs() <= GYRO_SCALE);
    }
    let baro = SysfsBarometer::open(&find_device(&sysfs, "ms5611").unwrap()).unwrap();
    tree.write_baro(95.5);
    assert!((baro.read_kpa().unwrap() - 95.5).abs() < 1e-9);
    let mag = SysfsMagnetometer::open(&find_device(&sysfs, "ak8963").unwrap()).unwrap();
    tree.write_mag([0.21, -0.03, 0.42]);
    let m = mag.read_gauss().unwrap();
    assert!(
        (m[0] - 0.21).abs() < 0.0015 && (m[2] - 0.42).abs() < 0.0015,
        "{m:?}"
    );
    drop(imu);
    assert_eq!(read_attribute(&device.join("buffer/enable")).unwrap(), "0");
    tree.remove();
    let _ = fs::remove_dir_all(&root);
}

#[test]
fn missing_devices_channels_and_bad_types_are_named() {
    let root = scratch("bad");
    let (sysfs, dev) = (root.join("sys"), root.join("dev"));
    let tree = StandinTree::create(&sysfs, &dev, ["mpu9250", "ms5611", "ak8963"], 800, 0).unwrap();
    let e = find_device(&sysfs, "icm42688").unwrap_err().to_string();
    assert!(
        e.contains("\"icm42688\"") && e.contains("mpu9250, ms5611, ak8963"),
        "{e}"
    );
    let device = find_device(&sysfs, "mpu9250").unwrap();
    fs::write(
        device.join("scan_elements/in_anglvel_y_type"),
        "le:q16/16>>0\n",
    )
    .unwrap();
    let e = BufferedImu::open(&device, &dev, "")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("in_anglvel_y_type") && e.contains("not a scan type"),
        "{e}"
    );
    fs::remove_file(device.join("scan_elements/in_accel_z_en")).unwrap();
    let e = BufferedImu::open(&device, &dev, "")
        .unwrap_err()
        .to_string();
    assert!(e.contains("no in_accel_z channel"), "{e}");
    let baro = find_device(&sysfs, "ms5611").unwrap();
    fs::write(baro.join("in_pressure_input"), "garbage\n").unwrap();
    let e = SysfsBarometer::open(&baro).unwrap_err().to_string();
    assert!(e.contains("is not a number"), "{e}");
    assert!(
        StandinTree::create(
            Path::new("/sys/bus/iio/devices"),
            &dev,
            ["a", "b", "c"],
            1,
            0
        )
        .is_err()
    );
    tree.remove();
    let _ = fs::remove_dir_all(&root);
}

/// xorshift64: a fixed sequence of random words.
fn random(seed: &mut u64) -> u64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    *seed
}

#[test]
fn random_scan_types_and_random_scans_never_panic_and_stay_inside_the_scan() {
    let mut seed = 0x2545_F491_4F6C_DD1Du64;
    let pieces = [
        "le", "be", "xe", ":", "s", "u", "q", "/", ">>", "X", "16", "12", "64", "8", "0", "4",
        "99", "",
    ];
    let mut types = Vec::new();
    for _ in 0..20_000 {
        let n = (random(&mut seed) % 8) as usize;
        let text: String = (0..n)
            .map(|_| pieces[(random(&mut seed) % pieces.len() as u64) as usize])
            .collect();
        if let Some(t) = ScanType::parse(&text) {
            assert!(
                t.bits as u32 + t.shift as u32 <= t.storage_bits as u32,
                "{text}"
            );
            types.push(t);
        }
    }
    for good in [
        "le:s16/16>>0",
        "be:u12/16>>4",
        "le:s64/64>>0",
        "be:s32/32>>0",
        "le:u8/8>>0",
    ] {
        types.push(ScanType::parse(good).unwrap());
    }
    for _ in 0..2000 {
        let n = 1 + (random(&mut seed) % 8) as usize;
        let channels: Vec<(u32, ScanType)> = (0..n)
            .map(|i| {
                (
                    i as u32,
                    types[(random(&mut seed) % types.len() as u64) as usize],
                )
            })
            .collect();
        let layout = ScanLayout::new(&channels);
        let scan: Vec<u8> = (0..layout.scan_bytes)
            .map(|_| random(&mut seed) as u8)
            .collect();
        for (i, (offset, t)) in layout.channels.iter().enumerate() {
            assert!(offset + t.bytes() * usize::from(t.repeat) <= layout.scan_bytes);
            assert_eq!(offset % t.bytes(), 0, "aligned to its size");
            let v = layout.value(&scan, i);
            if !t.signed && t.bits < 64 {
                assert!(v >= 0 && v < (1i64 << t.bits), "{v} {t:?}");
            }
        }
    }
}
