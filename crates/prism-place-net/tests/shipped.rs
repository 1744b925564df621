//! The shipped MSSPlace-G weights, loaded as the mapper loads them and run on a building that
//! no training or validation run saw (procedural seed 0; training used 100 and up, validation
//! 200 and up).

use prism_place_net::dataset::PlaceDataset;
use prism_place_net::recall::recall;
use prism_place_net::shipped::MSSPLACE_G;
use prism_place_net::{LearnedRecognizer, Variant};
use prism_sim::world::procedural::{ProceduralConfig, generate};
use prism_topomap::config::GridConfig;
use prism_topomap::place::PlaceRecognizer;

#[test]
fn the_shipped_mssplace_g_recognises_places_of_an_unseen_building() {
    let (recognizer, provenance) =
        LearnedRecognizer::from_weights(MSSPLACE_G, GridConfig::default()).unwrap();
    assert_eq!(provenance.model.variant, Variant::MssplaceG);
    let world = generate(&ProceduralConfig::new(0));
    let seen = [&provenance.train_worlds, &provenance.validation_worlds];
    assert!(
        seen.iter()
            .all(|worlds| !worlds.iter().any(|w| w == world.name())),
        "{} must be unseen: {seen:?}",
        world.name()
    );
    let data = PlaceDataset::render(
        &[world],
        &provenance.sensors,
        &provenance.model,
        &GridConfig::default(),
        1.0,
        0,
        |_, _| {},
    );
    // The recognizer's own path (one frame at a time, as in the mapper).
    let descriptors: Vec<Vec<f32>> = data
        .samples
        .iter()
        .map(|sample| {
            let input = prism_place_net::model::BatchInput {
                frames: 1,
                images: sample.images.clone(),
                bev: sample.bev.clone(),
            };
            recognizer.describe_input(&input)
        })
        .collect();
    assert!(
        descriptors
            .iter()
            .all(|d| d.len() == recognizer.dimension())
    );
    let result = recall(&data, &descriptors);
    // Table III's protocol on a 1 m grid of spots, as `bench place` runs it: a network that
    // learned nothing retrieves a frame within 5 m about as often as a random pick does.
    assert!(
        result.ar5 > 0.9,
        "AR@5 {:.3} on {} queries",
        result.ar5,
        result.queries
    );
    assert!(
        result.ar1 > 0.7,
        "AR@1 {:.3} on {} queries",
        result.ar1,
        result.queries
    );
}
