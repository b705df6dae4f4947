//! Artifacts of one entry per state, rendered on every core and written in
//! state order: the bytes are those a single thread writes, while the
//! largest artifacts (hundreds of megabytes at hundreds of parts) take a
//! fraction of the time.

use rayon::prelude::*;
use std::io::Write;

/// Entries rendered at once: enough to keep every core busy, few enough
/// that the rendered bytes held stay small (tens of megabytes).
const BATCH: usize = 64;

/// Renders every item with `render` and hands the bytes to `write` in
/// item order; each batch is written while the next one renders.
pub fn write_in_order<T: Sync, W: Send>(
    items: &[T],
    out: &mut W,
    render: impl Fn(&T, &mut Vec<u8>) + Sync,
    mut write: impl FnMut(&mut W, &T, &[u8]) -> std::io::Result<()> + Send,
) -> std::io::Result<()> {
    let render_batch = |batch: &[T]| -> Vec<Vec<u8>> {
        batch
            .par_iter()
            .map(|item| {
                let mut buf = Vec::new();
                render(item, &mut buf);
                buf
            })
            .collect()
    };
    let mut pending: Option<(&[T], Vec<Vec<u8>>)> = None;
    for batch in items.chunks(BATCH) {
        let (written, rendered) = rayon::join(
            || match pending.take() {
                Some((items, bytes)) => write_batch(out, items, &bytes, &mut write),
                None => Ok(()),
            },
            || render_batch(batch),
        );
        written?;
        pending = Some((batch, rendered));
    }
    match pending {
        Some((items, bytes)) => write_batch(out, items, &bytes, &mut write),
        None => Ok(()),
    }
}

fn write_batch<T, W>(
    out: &mut W,
    items: &[T],
    bytes: &[Vec<u8>],
    write: &mut impl FnMut(&mut W, &T, &[u8]) -> std::io::Result<()>,
) -> std::io::Result<()> {
    items
        .iter()
        .zip(bytes)
        .try_for_each(|(item, b)| write(out, item, b))
}

/// Writes `bytes` to `out`: the common `write` of [`write_in_order`].
pub fn plain<W: Write, T>(out: &mut W, _: &T, bytes: &[u8]) -> std::io::Result<()> {
    out.write_all(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_come_out_in_order_whatever_renders_first() {
        let items: Vec<u32> = (0..1000).collect();
        let mut out = Vec::new();
        write_in_order(
            &items,
            &mut out,
            |i, buf| {
                // Uneven work, so that batches finish out of order.
                std::thread::sleep(std::time::Duration::from_micros(u64::from(i % 7) * 20));
                buf.extend_from_slice(format!("{i},").as_bytes());
            },
            plain,
        )
        .unwrap();
        let expected: String = items.iter().map(|i| format!("{i},")).collect();
        assert_eq!(String::from_utf8(out).unwrap(), expected);
    }

    #[test]
    fn a_failed_write_stops_the_output() {
        let items: Vec<u32> = (0..300).collect();
        let mut written = 0usize;
        let result = write_in_order(
            &items,
            &mut written,
            |_, buf| buf.push(b'x'),
            |n, _, _| {
                *n += 1;
                if *n == 100 {
                    Err(std::io::Error::other("disk full"))
                } else {
                    Ok(())
                }
            },
        );
        assert_eq!(result.unwrap_err().to_string(), "disk full");
        assert_eq!(written, 100, "nothing is written after the failure");
    }
}
