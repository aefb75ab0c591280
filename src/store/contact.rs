//! The contact law in the database (migration 0007): `results.contact_model` and
//! `welds.contact_model` hold a [`ContactModel`] ("linear" | "hertz"), `sections.contact_model`
//! a [`ContactChoice`] ("linear" | "hertz" | "auto", NULL = the service's default). Both are
//! stored as their text name (`as_str`, which is also their JSON form) and read back here, so a
//! row decodes straight into the model's types.

use crate::model::{ContactChoice, ContactModel};
use sqlx::sqlite::{SqliteTypeInfo, SqliteValueRef};
use sqlx::Sqlite;

impl sqlx::Type<Sqlite> for ContactModel {
    fn type_info() -> SqliteTypeInfo {
        <String as sqlx::Type<Sqlite>>::type_info()
    }
    fn compatible(ty: &SqliteTypeInfo) -> bool {
        <String as sqlx::Type<Sqlite>>::compatible(ty)
    }
}

impl<'r> sqlx::Decode<'r, Sqlite> for ContactModel {
    fn decode(value: SqliteValueRef<'r>) -> Result<Self, sqlx::error::BoxDynError> {
        let text = <&str as sqlx::Decode<'r, Sqlite>>::decode(value)?;
        Ok(text.parse::<ContactModel>()?)
    }
}

impl sqlx::Type<Sqlite> for ContactChoice {
    fn type_info() -> SqliteTypeInfo {
        <String as sqlx::Type<Sqlite>>::type_info()
    }
    fn compatible(ty: &SqliteTypeInfo) -> bool {
        <String as sqlx::Type<Sqlite>>::compatible(ty)
    }
}

impl<'r> sqlx::Decode<'r, Sqlite> for ContactChoice {
    fn decode(value: SqliteValueRef<'r>) -> Result<Self, sqlx::error::BoxDynError> {
        let text = <&str as sqlx::Decode<'r, Sqlite>>::decode(value)?;
        Ok(text.parse::<ContactChoice>()?)
    }
}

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
