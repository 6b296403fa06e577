//! A small columnar table builder over arrow arrays: named typed columns, fixed-size vectors,
//! variable lists, all non-null, turned into one `RecordBatch`.

use arrow::array::{
    ArrayRef, BooleanArray, FixedSizeListArray, Float32Array, Float64Array, ListArray, RecordBatch, StringArray,
    UInt32Array,
};
use arrow::buffer::OffsetBuffer;
use arrow::datatypes::{DataType, Field, Schema};
use std::sync::Arc;

/// Columns being built, in schema order.
#[derive(Default)]
pub struct TableBuilder {
    fields: Vec<Field>,
    columns: Vec<ArrayRef>,
}

impl TableBuilder {
    pub fn new() -> Self {
        Self::default()
    }

    fn push(&mut self, name: &str, column: ArrayRef) -> &mut Self {
        self.fields.push(Field::new(name, column.data_type().clone(), false));
        self.columns.push(column);
        self
    }

    pub fn utf8(&mut self, name: &str, values: Vec<String>) -> &mut Self {
        self.push(name, Arc::new(StringArray::from(values)))
    }

    pub fn u32(&mut self, name: &str, values: Vec<u32>) -> &mut Self {
        self.push(name, Arc::new(UInt32Array::from(values)))
    }

    pub fn f32(&mut self, name: &str, values: Vec<f32>) -> &mut Self {
        self.push(name, Arc::new(Float32Array::from(values)))
    }

    pub fn f64(&mut self, name: &str, values: Vec<f64>) -> &mut Self {
        self.push(name, Arc::new(Float64Array::from(values)))
    }

    pub fn bool(&mut self, name: &str, values: Vec<bool>) -> &mut Self {
        self.push(name, Arc::new(BooleanArray::from(values)))
    }

    /// A fixed-size list of float32 per row (`width` values each, flattened in `values`).
    pub fn f32_vectors(&mut self, name: &str, width: i32, values: Vec<f32>) -> &mut Self {
        let item = Arc::new(Field::new("item", DataType::Float32, false));
        let array = FixedSizeListArray::try_new(item, width, Arc::new(Float32Array::from(values)), None)
            .expect("flattened length is a multiple of the width");
        self.push(name, Arc::new(array))
    }

    /// A fixed-size list of float64 per row.
    pub fn f64_vectors(&mut self, name: &str, width: i32, values: Vec<f64>) -> &mut Self {
        let item = Arc::new(Field::new("item", DataType::Float64, false));
        let array = FixedSizeListArray::try_new(item, width, Arc::new(Float64Array::from(values)), None)
            .expect("flattened length is a multiple of the width");
        self.push(name, Arc::new(array))
    }

    /// A variable-length list of float32 per row.
    pub fn f32_lists(&mut self, name: &str, rows: Vec<Vec<f32>>) -> &mut Self {
        let item = Arc::new(Field::new("item", DataType::Float32, false));
        let offsets = OffsetBuffer::from_lengths(rows.iter().map(|r| r.len()));
        let values: Vec<f32> = rows.into_iter().flatten().collect();
        let array = ListArray::try_new(item, offsets, Arc::new(Float32Array::from(values)), None)
            .expect("offsets match values");
        self.push(name, Arc::new(array))
    }

    /// A variable-length list of float64 per row.
    pub fn f64_lists(&mut self, name: &str, rows: Vec<Vec<f64>>) -> &mut Self {
        let item = Arc::new(Field::new("item", DataType::Float64, false));
        let offsets = OffsetBuffer::from_lengths(rows.iter().map(|r| r.len()));
        let values: Vec<f64> = rows.into_iter().flatten().collect();
        let array = ListArray::try_new(item, offsets, Arc::new(Float64Array::from(values)), None)
            .expect("offsets match values");
        self.push(name, Arc::new(array))
    }

    /// The finished batch.
    pub fn finish(&mut self) -> RecordBatch {
        let schema = Arc::new(Schema::new(std::mem::take(&mut self.fields)));
        RecordBatch::try_new(schema, std::mem::take(&mut self.columns)).expect("columns of equal length")
    }
}
