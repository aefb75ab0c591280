//! `weldforce token`: create, list and revoke API tokens in the database.

use super::CliError;
use crate::store::tokens::{self, Scope};
use crate::store::Database;

/// Arguments of `weldforce token`.
#[derive(Debug, clap::Args)]
pub struct TokenArgs {
    /// What to do.
    #[command(subcommand)]
    pub action: TokenAction,
}

/// Token subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum TokenAction {
    /// Create a token and print it alone on stdout, once (only its hash is stored).
    Create {
        /// `ingest` (uploads), `read` (queries, dashboards) or `admin` (sections, tokens; implies both).
        #[arg(long, value_name = "SCOPE")]
        scope: String,
        /// A name to recognise it by ("trolley 7").
        #[arg(long, default_value = "")]
        name: String,
        /// SQLite database file, or a postgres:// URL.
        #[arg(
            long,
            env = "WELDFORCE_DATABASE",
            default_value = "weldforce.db",
            value_name = "PATH|URL"
        )]
        database: Database,
    },
    /// List tokens (id, scope, name, created, revoked), tab-separated.
    List {
        /// SQLite database file, or a postgres:// URL.
        #[arg(
            long,
            env = "WELDFORCE_DATABASE",
            default_value = "weldforce.db",
            value_name = "PATH|URL"
        )]
        database: Database,
    },
    /// Revoke a token by its id (the part after `wf_`, before the second `_`).
    Revoke {
        /// The token id.
        token_id: String,
        /// SQLite database file, or a postgres:// URL.
        #[arg(
            long,
            env = "WELDFORCE_DATABASE",
            default_value = "weldforce.db",
            value_name = "PATH|URL"
        )]
        database: Database,
    },
}

async fn open(database: &Database) -> Result<crate::store::Db, CliError> {
    crate::store::open(database, 1)
        .await
        .map_err(|e| CliError::Runtime(format!("cannot open {database}: {e}")))
}

async fn run_async(action: TokenAction) -> Result<(), CliError> {
    let db_err = |e: crate::store::StoreError| CliError::Runtime(e.to_string());
    match action {
        TokenAction::Create {
            scope,
            name,
            database,
        } => {
            let scope: Scope = scope.parse().map_err(CliError::Usage)?;
            if name.chars().count() > 200 || name.chars().any(char::is_control) {
                return Err(CliError::Usage(
                    "--name: at most 200 characters, no control characters".into(),
                ));
            }
            let pool = open(&database).await?;
            let (token, _) = tokens::create(&pool, scope, &name).await.map_err(db_err)?;
            pool.close().await;
            println!("{token}");
        }
        TokenAction::List { database } => {
            let pool = open(&database).await?;
            for t in tokens::list(&pool).await.map_err(db_err)? {
                println!(
                    "{}\t{}\t{}\t{}\t{}",
                    t.token_id,
                    t.scope,
                    t.name,
                    t.created_at,
                    t.revoked_at.as_deref().unwrap_or("-")
                );
            }
            pool.close().await;
        }
        TokenAction::Revoke { token_id, database } => {
            let pool = open(&database).await?;
            let done = tokens::revoke(&pool, &token_id).await.map_err(db_err)?;
            pool.close().await;
            if !done {
                return Err(CliError::Usage(format!(
                    "no unrevoked token with id '{token_id}'"
                )));
            }
            eprintln!("revoked {token_id}");
        }
    }
    Ok(())
}

/// Runs `weldforce token`.
pub fn run(args: TokenArgs) -> Result<(), CliError> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::Runtime(format!("cannot start the runtime: {e}")))?;
    rt.block_on(run_async(args.action))
}
