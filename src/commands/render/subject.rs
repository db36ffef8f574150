//! `evr render`'s flags read into what to render.
use super::Args;
use anyhow::{Result, anyhow, bail};
use evr_core::pose::Pose;
use evr_core::profile::Profile;
use evr_generator::viz::view::ViewSubject;
use std::path::Path;

/// The pose, house and target asked for.
pub fn of(a: &Args, manifests: &Path) -> Result<ViewSubject> {
    if let (Some(id), Some(data)) = (&a.instance, &a.data) {
        let (data, id) = (data.clone(), id.clone());
        return Ok(ViewSubject::Instance { data, id });
    }
    let profile = Box::new(Profile::resolve(&a.profile, manifests)?);
    // clap asks for both without --instance.
    let (Some(house), Some(p)) = (a.house.clone(), a.pose.as_deref()) else {
        bail!("--house and --pose are required without --instance");
    };
    let pose = Pose::parse(p).ok_or_else(|| anyhow!("--pose: expected X,Z,YAW, got `{p}`"))?;
    let target = a.target.as_deref().map(object_id).transpose()?;
    Ok(ViewSubject::Pose {
        profile,
        house,
        pose,
        target,
    })
}

fn object_id(t: &str) -> Result<u32> {
    t.parse().map_err(|_| {
        anyhow!(
            "--target: expected an object id (a number from `evr house --json`), got `{t}`; \
             for a dataset instance use --instance ID --data DIR"
        )
    })
}
