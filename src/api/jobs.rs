//! `GET /api/v1/jobs/{job_id}`: state, counts and errors of a computation job.

use super::validate::clip;
use super::{ApiPath, AppError, AppState, RequireJobRead};
use crate::store::queue::{self, JobInfo};
use axum::extract::State;
use axum::Json;

/// One job's state.
pub async fn get_one(
    State(state): State<AppState>,
    _auth: RequireJobRead,
    ApiPath(job_id): ApiPath<String>,
) -> Result<Json<JobInfo>, AppError> {
    queue::get_job(&state.db, &job_id)
        .await?
        .map(Json)
        .ok_or_else(|| AppError::not_found(format!("job '{}' does not exist", clip(&job_id))))
}
