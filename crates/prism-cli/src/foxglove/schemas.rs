//! JSON Schemas of the Foxglove messages written (their well-known names and fields, see
//! <https://docs.foxglove.dev/docs/visualization/message-schemas>). Byte fields are base64
//! strings, as Foxglove reads them in JSON.

use serde_json::{Value, json};

fn number() -> Value {
    json!({ "type": "number" })
}

fn integer() -> Value {
    json!({ "type": "integer", "minimum": 0 })
}

fn string() -> Value {
    json!({ "type": "string" })
}

fn object(properties: Value) -> Value {
    json!({ "type": "object", "properties": properties })
}

fn array(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}

fn time() -> Value {
    object(json!({ "sec": integer(), "nsec": integer() }))
}

fn vector3() -> Value {
    object(json!({ "x": number(), "y": number(), "z": number() }))
}

fn quaternion() -> Value {
    object(json!({ "x": number(), "y": number(), "z": number(), "w": number() }))
}

fn pose() -> Value {
    object(json!({ "position": vector3(), "orientation": quaternion() }))
}

fn color() -> Value {
    object(json!({ "r": number(), "g": number(), "b": number(), "a": number() }))
}

fn titled(title: &str, mut schema: Value) -> Value {
    schema["title"] = json!(title);
    schema["$schema"] = json!("http://json-schema.org/draft-07/schema#");
    schema
}

/// `foxglove.FrameTransform`.
pub fn frame_transform() -> Value {
    titled(
        "foxglove.FrameTransform",
        object(json!({
            "timestamp": time(),
            "parent_frame_id": string(),
            "child_frame_id": string(),
            "translation": vector3(),
            "rotation": quaternion(),
        })),
    )
}

/// `foxglove.LaserScan`.
pub fn laser_scan() -> Value {
    titled(
        "foxglove.LaserScan",
        object(json!({
            "timestamp": time(),
            "frame_id": string(),
            "pose": pose(),
            "start_angle": number(),
            "end_angle": number(),
            "ranges": array(number()),
            "intensities": array(number()),
        })),
    )
}

/// `foxglove.Grid`.
pub fn grid() -> Value {
    titled(
        "foxglove.Grid",
        object(json!({
            "timestamp": time(),
            "frame_id": string(),
            "pose": pose(),
            "column_count": integer(),
            "cell_size": object(json!({ "x": number(), "y": number() })),
            "row_stride": integer(),
            "cell_stride": integer(),
            "fields": array(object(json!({
                "name": string(),
                "offset": integer(),
                "type": integer(),
            }))),
            "data": { "type": "string", "contentEncoding": "base64" },
        })),
    )
}

/// `foxglove.SceneUpdate` with the primitives written (spheres, lines, texts); the other
/// primitive lists are written empty.
pub fn scene_update() -> Value {
    let sphere = object(json!({ "pose": pose(), "size": vector3(), "color": color() }));
    let line = object(json!({
        "type": integer(),
        "pose": pose(),
        "thickness": number(),
        "scale_invariant": { "type": "boolean" },
        "points": array(vector3()),
        "color": color(),
        "colors": array(color()),
        "indices": array(integer()),
    }));
    let text = object(json!({
        "pose": pose(),
        "billboard": { "type": "boolean" },
        "font_size": number(),
        "scale_invariant": { "type": "boolean" },
        "color": color(),
        "text": string(),
    }));
    let entity = object(json!({
        "timestamp": time(),
        "frame_id": string(),
        "id": string(),
        "lifetime": time(),
        "frame_locked": { "type": "boolean" },
        "metadata": array(object(json!({ "key": string(), "value": string() }))),
        "arrows": array(object(json!({}))),
        "cubes": array(object(json!({}))),
        "spheres": array(sphere),
        "cylinders": array(object(json!({}))),
        "lines": array(line),
        "triangles": array(object(json!({}))),
        "texts": array(text),
        "models": array(object(json!({}))),
    }));
    titled(
        "foxglove.SceneUpdate",
        object(json!({
            "deletions": array(object(json!({
                "timestamp": time(),
                "type": integer(),
                "id": string(),
            }))),
            "entities": array(entity),
        })),
    )
}
