//! Writing results so that a crash, a full disk or a second writer never leaves a damaged file.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// Writes `bytes` to `path` through a temporary file in the same folder, synced and then
/// renamed over `path`: readers see the old file or the new one, never a part.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = temporary_sibling(path, "")?;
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

/// The temporary file `path` is written through: `.NAME.tmp-PID` plus `extension` (for
/// writers that pick a format by it), in the same folder so that the rename is atomic.
fn temporary_sibling(path: &Path, extension: &str) -> anyhow::Result<PathBuf> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let file_name = path
        .file_name()
        .with_context(|| format!("{} is not a file path", path.display()))?;
    Ok(dir.join(format!(
        ".{}.tmp-{}{extension}",
        file_name.to_string_lossy(),
        std::process::id()
    )))
}

/// The process that writes through the temporary file named `name`, if it is one
/// ([`temporary_sibling`]'s names).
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

/// Draws a `size` PNG with `draw` and puts it at `path` atomically: the PNG backend writes its
/// own file, so it draws to a temporary name in the same folder that is then renamed.
pub fn write_png_atomically(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(Area<plotters::backend::BitMapBackend>) -> DrawResult<()>,
) -> anyhow::Result<()> {
    // The extension stays last: the backend picks the image format by it.
    let tmp = temporary_sibling(path, ".png")?;
    let drawn = (|| -> DrawResult<()> {
        use plotters::drawing::IntoDrawingArea;
        let root = plotters::backend::BitMapBackend::new(&tmp, size).into_drawing_area();
        draw(root.clone())?;
        root.present()?;
        Ok(())
    })();
    let renamed = drawn
        .map_err(|e| anyhow::anyhow!("drawing {}: {e}", path.display()))
        .and_then(|()| {
            std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
        });
    if renamed.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    renamed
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
        let tmp = temporary_sibling(Path::new("run/curves.png"), ".png").unwrap();
        let name = tmp.file_name().unwrap().to_str().unwrap();
        assert_eq!(temporary_owner(name), Some(std::process::id()));
        let tmp = temporary_sibling(Path::new("checkpoint.ckpt"), "").unwrap();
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
