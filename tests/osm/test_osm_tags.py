import math

from geosense.osm import tags as T


def test_widths_and_lengths():
    assert T.street_width_m({"highway": "residential"}) == 6.0
    assert T.street_width_m({"highway": "secondary", "width": "11.5 m"}) == 11.5
    assert T.street_width_m({"highway": "secondary", "width": "bogus", "lanes": "2"}) == 7.0
    assert (
        T.street_width_m({"highway": "pedestrian", "width": "0"}) == T.DEFAULT_WIDTH_M["pedestrian"]
    )
    assert math.isnan(T.parse_length_m("-3"))


def test_landmark_selection():
    assert T.landmark_kind({"name": "X", "amenity": "pharmacy"}) == "amenity=pharmacy"
    assert T.landmark_kind({"name": "X", "building": "yes"}) is None
    assert T.landmark_kind({"name": "  ", "shop": "books"}) is None
    assert T.landmark_kind({"name": "X", "shop": "no", "craft": "tailor"}) == "craft=tailor"


def test_sign_texts_split_and_dedupe():
    tags = {
        "name": "Rewe",
        "brand": "REWE;Rewe City",
        "name:de": "Rewe",
        "inscription": "Seit 1927",
    }
    assert T.sign_texts(tags) == ("Rewe", "REWE", "Rewe City", "Seit 1927")
