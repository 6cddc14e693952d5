//! Writing results so that a crash, a full disk or a second writer never leaves a damaged file.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// Writes `bytes` to `path` through a temporary file in the same folder, synced and then
/// renamed over `path`: readers see the old file or the new one, never a part.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = temporary_sibling(path)?;
    let result = (|| -> std::io::Result<()> {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("cannot write {}", path.display()))
}

/// The folder a file path is in: its parent, or `.` for a bare file name.
pub fn folder_of(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// The temporary file `path` is written through: `.NAME.tmp-PID`, in the same folder so that
/// the rename is atomic.
fn temporary_sibling(path: &Path) -> anyhow::Result<PathBuf> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let file_name = path
        .file_name()
        .with_context(|| format!("{} is not a file path", path.display()))?;
    Ok(dir.join(format!(
        ".{}.tmp-{}",
        file_name.to_string_lossy(),
        std::process::id()
    )))
}

/// The process that writes through the temporary file named `name`, if it is one
/// ([`temporary_sibling`]'s names, or an earlier version's with an extension after the PID).
pub fn temporary_owner(name: &str) -> Option<u32> {
    let (_, tail) = name.strip_prefix('.')?.rsplit_once(".tmp-")?;
    let digits = tail.split('.').next()?;
    digits.parse().ok()
}

/// Writes `text` to standard output; a closed pipe (`stride … | head`) comes back as an error
/// that `main` treats as success rather than a panic.
pub fn print(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .context("writing to standard output")
}

/// What plotters' drawing calls return.
pub type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

type Area<DB> = plotters::drawing::DrawingArea<DB, plotters::coord::Shift>;

/// Draws a `size` PNG with `draw` and writes it to `path` atomically (drawn into memory, then
/// encoded by [`encode_png_rgb`]).
pub fn write_png_atomically(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(Area<plotters::backend::BitMapBackend>) -> DrawResult<()>,
) -> anyhow::Result<()> {
    let mut pixels = vec![0u8; size.0 as usize * size.1 as usize * 3];
    (|| -> DrawResult<()> {
        use plotters::drawing::IntoDrawingArea;
        let root =
            plotters::backend::BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        draw(root.clone())?;
        root.present()?;
        Ok(())
    })()
    .map_err(|e| anyhow::anyhow!("drawing {}: {e}", path.display()))?;
    write_atomically(path, &encode_png_rgb(&pixels, size.0, size.1)?)
}

/// An 8-bit RGB image (rows top to bottom, 3 bytes a pixel) as PNG bytes.
pub fn encode_png_rgb(pixels: &[u8], width: u32, height: u32) -> anyhow::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut bytes, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().context("encoding the PNG")?;
        writer
            .write_image_data(pixels)
            .context("encoding the PNG")?;
    }
    Ok(bytes)
}

/// Draws a `size` SVG with `draw` and writes it to `path` atomically.
pub fn write_svg_atomically(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(Area<plotters::backend::SVGBackend>) -> DrawResult<()>,
) -> anyhow::Result<()> {
    let mut svg = String::new();
    {
        use plotters::drawing::IntoDrawingArea;
        let root = plotters::backend::SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw(root.clone()).map_err(|e| anyhow::anyhow!("drawing {}: {e}", path.display()))?;
        root.present()
            .map_err(|e| anyhow::anyhow!("drawing {}: {e}", path.display()))?;
    }
    write_atomically(path, svg.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("stride-output-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.csv");
        std::fs::write(&path, "old").unwrap();
        write_atomically(&path, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn temporary_files_name_their_writer() {
        let tmp = temporary_sibling(Path::new("run/curves.png")).unwrap();
        let name = tmp.file_name().unwrap().to_str().unwrap();
        assert_eq!(temporary_owner(name), Some(std::process::id()));
        assert_eq!(temporary_owner(".curves.png.tmp-41.png"), Some(41));
        let tmp = temporary_sibling(Path::new("checkpoint.ckpt")).unwrap();
        assert_eq!(tmp.parent(), Some(Path::new(".")));
        let name = tmp.file_name().unwrap().to_str().unwrap();
        assert_eq!(temporary_owner(name), Some(std::process::id()));
        for other in ["checkpoint.ckpt", ".hidden", ".a.tmp-x", "a.tmp-12"] {
            assert_eq!(temporary_owner(other), None, "{other}");
        }
    }

    #[test]
    fn a_missing_folder_is_an_error_naming_the_path() {
        let err = write_atomically(Path::new("/no/such/dir/a.csv"), b"x").unwrap_err();
        assert!(format!("{err:#}").contains("/no/such/dir/a.csv"));
    }
}
