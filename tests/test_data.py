"""imuvib.data: names of what a chapter was pointed at."""

from imuvib import data


def test_display_name_of_a_data_set_and_of_a_file(tmp_path):
    assert data.display_name("flight") == "flight"
    assert data.display_name(str(tmp_path / "runs" / "my_flight.csv")) == "my_flight.csv"
    assert data.display_name(tmp_path / "x.csv") == "x.csv"
