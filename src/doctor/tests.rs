#![allow(
    clippy::unwrap_used,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]
use super::*;

/// A machine as a directory tree: `files` are (path under the root, content).
struct FakeHost {
    host: Host,
}

impl FakeHost {
    fn new(tag: &str, files: &[(&str, &str)]) -> Self {
        let root =
            std::env::temp_dir().join(format!("rtflight-doctor-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        for (path, text) in files {
            let p = root.join(path.trim_start_matches('/'));
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        }
        std::fs::create_dir_all(&root).unwrap();
        Self {
            host: Host { root },
        }
    }
}

impl Drop for FakeHost {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.host.root);
    }
}

fn config_with(edit: &[(&str, &str)]) -> Config {
    let mut text = Config::embedded_default().unwrap().to_toml();
    for (from, to) in edit {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    let dir = std::env::temp_dir().join(format!("rtflight-doctor-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let path = dir.join(format!("{n}.toml"));
    std::fs::write(&path, text).unwrap();
    let c = Config::load(&path).unwrap();
    std::fs::remove_file(&path).ok();
    c
}

#[test]
fn cpu_lists_parse_as_the_kernel_writes_them() {
    assert_eq!(parse_cpu_list("0-3,6\n"), Some(vec![0, 1, 2, 3, 6]));
    assert_eq!(parse_cpu_list("1"), Some(vec![1]));
    assert_eq!(parse_cpu_list(""), Some(vec![]));
    assert_eq!(parse_cpu_list("a-b"), None);
}

#[test]
fn preempt_rt_is_read_from_sys_or_the_kernel_version() {
    let rt = FakeHost::new("rt", &[("/sys/kernel/realtime", "1\n")]);
    assert_eq!(preempt_rt(&rt.host).status, Status::Pass);
    let rt = FakeHost::new(
        "rtv",
        &[("/proc/sys/kernel/version", "#1 SMP PREEMPT_RT Debian\n")],
    );
    assert_eq!(preempt_rt(&rt.host).status, Status::Pass);
    let plain = FakeHost::new(
        "plain",
        &[("/proc/sys/kernel/version", "#1 SMP PREEMPT_DYNAMIC\n")],
    );
    let c = preempt_rt(&plain.host);
    assert_eq!(c.status, Status::Warn);
    assert!(c.fix.contains("linux-image-rt"), "{c:?}");
}

#[test]
fn rt_throttling_on_is_a_warning_with_its_figures_and_the_sysctl() {
    let on = FakeHost::new(
        "thr",
        &[
            ("/proc/sys/kernel/sched_rt_runtime_us", "950000\n"),
            ("/proc/sys/kernel/sched_rt_period_us", "1000000\n"),
        ],
    );
    let c = rt_throttling(&on.host);
    assert_eq!(c.status, Status::Warn);
    assert!(
        c.measured.contains("parked for 50 ms of every 1000 ms"),
        "{c:?}"
    );
    assert!(c.fix.contains("sched_rt_runtime_us=-1"), "{c:?}");
    let off = FakeHost::new("nothr", &[("/proc/sys/kernel/sched_rt_runtime_us", "-1\n")]);
    let c = rt_throttling(&off.host);
    assert_eq!(c.status, Status::Pass);
    assert!(c.fix.is_empty());
    // A runtime of the whole period throttles nothing.
    let whole = FakeHost::new(
        "whole",
        &[
            ("/proc/sys/kernel/sched_rt_runtime_us", "1000000\n"),
            ("/proc/sys/kernel/sched_rt_period_us", "1000000\n"),
        ],
    );
    assert_eq!(rt_throttling(&whole.host).status, Status::Pass);
}

#[test]
fn timers_need_high_resolution_and_report_the_tick() {
    let good = FakeHost::new(
        "hrt",
        &[
            ("/proc/sys/kernel/osrelease", "6.1.0-rt\n"),
            (
                "/boot/config-6.1.0-rt",
                "CONFIG_HZ_250=y\nCONFIG_HZ=250\nCONFIG_HIGH_RES_TIMERS=y\n",
            ),
        ],
    );
    let c = timers(&good.host);
    assert_eq!(c.status, Status::Pass, "{c:?}");
    assert!(c.measured.contains("CONFIG_HZ=250"), "{c:?}");
    let bad = FakeHost::new(
        "nohrt",
        &[
            ("/proc/sys/kernel/osrelease", "5.0\n"),
            (
                "/boot/config-5.0",
                "CONFIG_HZ=100\n# CONFIG_HIGH_RES_TIMERS is not set\n",
            ),
        ],
    );
    assert_eq!(timers(&bad.host).status, Status::Fail);
    let none = FakeHost::new("nocfg", &[("/proc/sys/kernel/osrelease", "5.0\n")]);
    assert_eq!(timers(&none.host).status, Status::Warn);
}

#[test]
fn a_slow_clocksource_is_a_warning() {
    let tsc = FakeHost::new(
        "tsc",
        &[(
            "/sys/devices/system/clocksource/clocksource0/current_clocksource",
            "tsc\n",
        )],
    );
    assert_eq!(clocksource(&tsc.host).status, Status::Pass);
    let hpet = FakeHost::new(
        "hpet",
        &[(
            "/sys/devices/system/clocksource/clocksource0/current_clocksource",
            "hpet\n",
        )],
    );
    assert_eq!(clocksource(&hpet.host).status, Status::Warn);
}

#[test]
fn a_core_the_machine_does_not_have_fails_and_names_the_key() {
    let two = FakeHost::new("cores", &[("/sys/devices/system/cpu/online", "0-1\n")]);
    let c = cores(&two.host, &Config::embedded_default().unwrap());
    assert_eq!(c.status, Status::Pass, "{c:?}");
    let seven = config_with(&[("[runtime.mixer]\ncore = 0", "[runtime.mixer]\ncore = 7")]);
    let c = cores(&two.host, &seven);
    assert_eq!(c.status, Status::Fail, "{c:?}");
    assert!(c.measured.contains("[runtime.mixer] core = 7"), "{c:?}");
    assert!(c.fix.contains("0-1"), "{c:?}");
}

#[test]
fn isolation_is_read_from_the_kernel_command_line_flags_and_all() {
    let config = Config::embedded_default().unwrap();
    let chain = chain_cores(&config);
    let list: Vec<String> = chain.iter().map(usize::to_string).collect();
    let list = list.join(",");
    let isolated = FakeHost::new(
        "iso",
        &[(
            "/proc/cmdline",
            &format!(
                "BOOT_IMAGE=/vmlinuz isolcpus=nohz,domain,{list} nohz_full={list} rcu_nocbs={list} quiet\n"
            ),
        )],
    );
    let c = isolation(&isolated.host, &config);
    assert_eq!(c.status, Status::Pass, "{c:?}");
    let half = FakeHost::new(
        "half",
        &[("/proc/cmdline", &format!("isolcpus={list} quiet\n"))],
    );
    let c = isolation(&half.host, &config);
    assert_eq!(c.status, Status::Warn, "{c:?}");
    assert!(c.measured.contains("nohz_full, rcu_nocbs"), "{c:?}");
    assert!(c.fix.contains(&format!("nohz_full={list}")), "{c:?}");
}

#[test]
fn a_governor_other_than_performance_on_a_chain_core_is_a_warning() {
    let config = Config::embedded_default().unwrap();
    let core = chain_cores(&config)[0];
    let path = format!("/sys/devices/system/cpu/cpu{core}/cpufreq/scaling_governor");
    let save = FakeHost::new("gov", &[(&path, "powersave\n")]);
    let c = governor(&save.host, &config);
    assert_eq!(c.status, Status::Warn, "{c:?}");
    assert!(c.measured.contains("powersave"), "{c:?}");
    let fast = FakeHost::new("perf", &[(&path, "performance\n")]);
    assert_eq!(governor(&fast.host, &config).status, Status::Pass);
    // A VM without cpufreq.
    let none = FakeHost::new("nogov", &[]);
    assert_eq!(governor(&none.host, &config).status, Status::Pass);
}

#[test]
fn irqbalance_is_found_among_the_processes() {
    let running = FakeHost::new(
        "irq",
        &[
            ("/proc/1/comm", "systemd\n"),
            ("/proc/412/comm", "irqbalance\n"),
        ],
    );
    assert_eq!(irqbalance(&running.host).status, Status::Warn);
    let not = FakeHost::new(
        "noirq",
        &[
            ("/proc/1/comm", "systemd\n"),
            ("/proc/self/comm", "irqbalance\n"),
        ],
    );
    // `self` is not a pid directory.
    assert_eq!(irqbalance(&not.host).status, Status::Pass);
}

#[test]
fn remove_ipc_deletes_a_regular_users_segments_unless_turned_off() {
    let default = FakeHost::new(
        "ipc",
        &[("/etc/systemd/logind.conf", "[Login]\n#RemoveIPC=yes\n")],
    );
    let c = remove_ipc(&default.host, 1000, "pi");
    assert_eq!(c.status, Status::Fail, "{c:?}");
    assert!(c.measured.contains("RemoveIPC=yes"), "{c:?}");
    assert!(c.fix.contains("RemoveIPC=no"), "{c:?}");
    // Root and system users are exempt.
    assert_eq!(remove_ipc(&default.host, 0, "root").status, Status::Pass);
    assert_eq!(
        remove_ipc(&default.host, 998, "rtflight").status,
        Status::Pass
    );
    // A drop-in turns it off; login.defs moves the system range.
    let off = FakeHost::new(
        "ipcoff",
        &[
            ("/etc/systemd/logind.conf", "[Login]\nRemoveIPC=yes\n"),
            (
                "/etc/systemd/logind.conf.d/rtflight.conf",
                "[Login]\nRemoveIPC=no\n",
            ),
            ("/etc/login.defs", "SYS_UID_MAX 499\n"),
        ],
    );
    assert_eq!(remove_ipc(&off.host, 1000, "pi").status, Status::Pass);
    assert_eq!(first_regular_uid(&off.host), 500);
}

#[test]
fn swap_matters_only_when_memory_is_not_locked() {
    let swap = FakeHost::new(
        "swap",
        &[(
            "/proc/swaps",
            "Filename Type Size Used Priority\n/dev/sda2 partition 1000 0 -2\n",
        )],
    );
    let locked = Config::embedded_default().unwrap();
    assert_eq!(super::swap(&swap.host, &locked).status, Status::Pass);
    let unlocked = config_with(&[("mlockall = true", "mlockall = false")]);
    assert_eq!(super::swap(&swap.host, &unlocked).status, Status::Warn);
}

#[test]
fn a_missing_serial_port_fails_and_a_config_without_one_passes() {
    assert_eq!(
        serial_ports(&Config::embedded_default().unwrap()).status,
        Status::Pass
    );
    let c = config_with(&[(
        "link_2 = \"\"",
        "link_2 = \"serial:/dev/rtflight-no-such-port:57600\"",
    )]);
    let check = serial_ports(&c);
    assert_eq!(check.status, Status::Fail, "{check:?}");
    assert!(
        check.measured.contains("/dev/rtflight-no-such-port"),
        "{check:?}"
    );
    // Something that is not a character device.
    let c = config_with(&[("link_2 = \"\"", "link_2 = \"serial:/etc/hostname:57600\"")]);
    assert!(serial_ports(&c).measured.contains("not a character device"));
}

#[test]
fn the_latency_verdict_weighs_the_worst_wake_up_against_the_period() {
    let probe = |max_ns| Probe {
        samples: 100,
        p50_ns: 10_000,
        p99_ns: 40_000,
        max_ns,
    };
    let period = 1_250_000;
    assert_eq!(
        latency_verdict(&probe(100_000), period, Some(1), 80).status,
        Status::Pass
    );
    assert_eq!(
        latency_verdict(&probe(900_000), period, Some(1), 80).status,
        Status::Warn
    );
    let c = latency_verdict(&probe(2_000_000), period, None, 80);
    assert_eq!(c.status, Status::Fail);
    assert!(c.measured.contains("max 2000.0 µs"), "{c:?}");
    // The probe itself: a short run here wakes every period.
    let p = run_probe(None, 0, 1_000_000, 0.05);
    assert_eq!(p.samples, 50);
    assert!(p.p50_ns <= p.max_ns);
}
