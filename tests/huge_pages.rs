//! The huge-page allocator, installed as this test binary's global
//! allocator: blocks keep their contents through allocation, zeroing and
//! growth, and on Linux with transparent huge pages the large ones carry
//! the kernel's huge-page advice (`hg` in `/proc/self/smaps`). Whether the
//! kernel then finds free huge pages depends on the machine, so that is
//! not tested; BENCHMARKS.md counts the page faults.

use hexcal::huge_pages::{HugePages, THRESHOLD};

#[global_allocator]
static ALLOC: HugePages = HugePages;

/// The `VmFlags` of the mapping that holds `addr`, from `/proc/self/smaps`.
#[cfg(target_os = "linux")]
fn vm_flags(addr: usize) -> Option<Vec<String>> {
    let smaps = std::fs::read_to_string("/proc/self/smaps").ok()?;
    let mut inside = false;
    for line in smaps.lines() {
        let range = line
            .split_whitespace()
            .next()
            .and_then(|r| r.split_once('-'))
            .and_then(|(a, b)| {
                Some((
                    usize::from_str_radix(a, 16).ok()?,
                    usize::from_str_radix(b, 16).ok()?,
                ))
            });
        if let Some((lo, hi)) = range.filter(|_| !line.starts_with("VmFlags")) {
            inside = (lo..hi).contains(&addr);
        } else if inside {
            if let Some(flags) = line.strip_prefix("VmFlags:") {
                return Some(flags.split_whitespace().map(str::to_string).collect());
            }
        }
    }
    None
}

#[test]
fn large_blocks_keep_their_contents_through_zeroing_and_growth() {
    let n = 3 * THRESHOLD / 8;
    let zeros = vec![0.0f64; n];
    assert!(zeros.iter().all(|v| *v == 0.0));
    let mut grown: Vec<u64> = Vec::new();
    for i in 0..(THRESHOLD as u64) {
        grown.push(i * 7 + 1);
    }
    assert!(grown.capacity() * 8 >= 2 * THRESHOLD);
    let sum: u64 = grown.iter().sum();
    let k = THRESHOLD as u64;
    assert_eq!(sum, 7 * k * (k - 1) / 2 + k);
    let small = vec![5u8; 1000];
    assert_eq!(small.iter().map(|&v| u32::from(v)).sum::<u32>(), 5000);
}

#[cfg(target_os = "linux")]
#[test]
fn large_blocks_carry_the_huge_page_advice() {
    if !std::path::Path::new("/sys/kernel/mm/transparent_hugepage/enabled").exists() {
        eprintln!("this kernel has no transparent huge pages: nothing to advise");
        return;
    }
    let large = vec![1.0f64; THRESHOLD / 8 + 1];
    let flags = vm_flags(large.as_ptr() as usize + THRESHOLD / 2).expect("the block's mapping");
    assert!(flags.iter().any(|f| f == "hg"), "flags {flags:?}");
    assert_eq!(large.iter().sum::<f64>(), (THRESHOLD / 8 + 1) as f64);
}
