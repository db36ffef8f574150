//! Output folders a command owns (issue 38): a command writes only into a folder that does not
//! exist yet, is empty, or holds its own earlier output — named by a marker file it writes
//! first — so it never overwrites a file it did not write.
use crate::error::{Error, Result, write_atomic};
use std::path::Path;

/// Checks that `dir` may take `evr <command>`'s output: it does not exist, is empty, holds
/// `marker`, or passes `earlier` (an output of a version before the marker, recognised by its
/// files). Any other folder is refused with a one-line error naming it.
pub fn check(
    dir: &Path,
    marker: &str,
    command: &str,
    earlier: impl Fn(&Path) -> bool,
) -> Result<()> {
    let mut entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(Error::io(dir, e)),
    };
    if entries.next().is_none() || dir.join(marker).is_file() || earlier(dir) {
        return Ok(());
    }
    Err(Error::invalid(
        "--out",
        format!(
            "{} holds files that `evr {command}` did not write (it has no {marker}): choose a \
             new or empty folder",
            dir.display()
        ),
    ))
}

/// [`check`], then creates `dir` and writes `marker` into it: the folder is `command`'s from
/// now on.
pub fn claim(
    dir: &Path,
    marker: &str,
    command: &str,
    earlier: impl Fn(&Path) -> bool,
) -> Result<()> {
    check(dir, marker, command, earlier)?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let path = dir.join(marker);
    if !path.is_file() {
        write_atomic(&path, format!("written by evr {command}\n").as_bytes())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_is_taken_when_new_empty_or_marked_and_refused_otherwise() {
        let root = std::env::temp_dir().join(format!("evr-out-dir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let new = root.join("new");
        claim(&new, ".evr-x", "x", |_| false).unwrap();
        assert!(new.join(".evr-x").is_file());
        claim(&new, ".evr-x", "x", |_| false).unwrap();
        let user = root.join("user");
        std::fs::create_dir_all(&user).unwrap();
        std::fs::write(user.join("README.md"), "mine").unwrap();
        let e = claim(&user, ".evr-x", "x", |_| false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("user") && e.contains(".evr-x") && !e.contains('\n'),
            "{e}"
        );
        assert_eq!(
            std::fs::read_to_string(user.join("README.md")).unwrap(),
            "mine"
        );
        assert!(!user.join(".evr-x").exists());
        claim(&user, ".evr-x", "x", |d| d.join("README.md").is_file()).unwrap();
        std::fs::remove_dir_all(&root).ok();
    }
}
