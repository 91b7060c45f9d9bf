from geosense.text import normalize_text


def test_normalize_keeps_scripts():
    assert normalize_text("Кофе Хаус") == "кофе хаус"
    assert normalize_text("Йогурт") == "йогурт"
    assert normalize_text("ÉCOLE d'Art") == "ecole d art"
    assert normalize_text("Volksbank   Freiburg!") == "volksbank freiburg"
