//! Ten million rows are read in one pass into typed per-pose vectors: the
//! memory used grows by about the size of those vectors, not by a second
//! copy of the file. (Alone in its test binary: it reads the process's peak
//! memory.)

use hexcal::io::table::read_dataset;
use std::io::Write;

fn peak_rss_bytes() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|kb| kb.parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

#[test]
fn ten_million_rows_are_streamed() {
    let n = 10_000_000usize;
    let path = std::env::temp_dir().join(format!("hexcal-10M-{}.csv", std::process::id()));
    {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        writeln!(w, "L1,L2,L3,L4,L5,L6").unwrap();
        for k in 0..n {
            let v = 600 + (k % 97);
            writeln!(w, "{v},{v}.5,{v},{v}.25,{v},{v}.75").unwrap();
        }
    }
    let file_bytes = std::fs::metadata(&path).unwrap().len();
    let before = peak_rss_bytes();
    let data = read_dataset(&path).unwrap();
    let after = peak_rss_bytes();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(data.len(), n);
    let legs = data.legs.as_ref().unwrap();
    let v = (600 + (n - 1) % 97) as f64;
    assert_eq!(legs[n - 1], [v, v + 0.5, v, v + 0.25, v, v + 0.75]);
    // Typed storage: 6 readings + 1 line number per row.
    let typed = (n * (6 * 8 + 8)) as u64;
    let growth = after.saturating_sub(before);
    eprintln!(
        "10M rows: peak memory grew by {} MiB for {} MiB of typed rows (file {} MiB)",
        growth >> 20,
        typed >> 20,
        file_bytes >> 20
    );
    assert!(
        growth < typed + typed / 4 + (64 << 20),
        "peak memory grew by {} MiB for {} MiB of typed rows (file {} MiB)",
        growth >> 20,
        typed >> 20,
        file_bytes >> 20
    );
}
