//! The contact law in the database (migration 0007): `results.contact_model` and
//! `welds.contact_model` hold a [`ContactModel`] ("linear" | "hertz"), `sections.contact_model`
//! a [`ContactChoice`] ("linear" | "hertz" | "auto", NULL = the service's default). Both are
//! stored as their text name (`as_str`, which is also their JSON form) and read back here, so a
//! row decodes straight into the model's types.

use crate::model::{ContactChoice, ContactModel};

/// Implements `sqlx::Type` and `sqlx::Decode` on every backend for a type stored as its
/// text form, decoded by `$parse` (a `fn(&str) -> Result<Self, E>`).
macro_rules! text_column {
    ($t:ty, $parse:expr) => {
        impl<DB: sqlx::Database> sqlx::Type<DB> for $t
        where
            String: sqlx::Type<DB>,
        {
            fn type_info() -> DB::TypeInfo {
                <String as sqlx::Type<DB>>::type_info()
            }
            fn compatible(ty: &DB::TypeInfo) -> bool {
                <String as sqlx::Type<DB>>::compatible(ty)
            }
        }

        impl<'r, DB: sqlx::Database> sqlx::Decode<'r, DB> for $t
        where
            &'r str: sqlx::Decode<'r, DB>,
        {
            fn decode(
                value: <DB as sqlx::Database>::ValueRef<'r>,
            ) -> Result<Self, sqlx::error::BoxDynError> {
                let text = <&'r str as sqlx::Decode<'r, DB>>::decode(value)?;
                Ok($parse(text)?)
            }
        }
    };
}
pub(crate) use text_column;

text_column!(ContactModel, str::parse::<ContactModel>);
text_column!(ContactChoice, str::parse::<ContactChoice>);

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn contact_names_round_trip_through_sqlite() {
        let mut conn = <sqlx::SqliteConnection as sqlx::Connection>::connect("sqlite::memory:")
            .await
            .unwrap();
        for m in [ContactModel::Linear, ContactModel::Hertz] {
            let (back,): (ContactModel,) = sqlx::query_as("SELECT ?")
                .bind(m.as_str())
                .fetch_one(&mut conn)
                .await
                .unwrap();
            assert_eq!(back, m);
        }
        for c in [
            ContactChoice::Linear,
            ContactChoice::Hertz,
            ContactChoice::Auto,
        ] {
            let (back,): (Option<ContactChoice>,) = sqlx::query_as("SELECT ?")
                .bind(c.as_str())
                .fetch_one(&mut conn)
                .await
                .unwrap();
            assert_eq!(back, Some(c));
        }
        let (none,): (Option<ContactChoice>,) = sqlx::query_as("SELECT NULL")
            .fetch_one(&mut conn)
            .await
            .unwrap();
        assert_eq!(none, None);
        let bad: Result<(ContactModel,), _> = sqlx::query_as("SELECT 'quadratic'")
            .fetch_one(&mut conn)
            .await;
        assert!(
            bad.is_err(),
            "an unknown name is a decode error, not a default"
        );
    }
}
