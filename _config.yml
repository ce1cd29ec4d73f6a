# Jupyter Book 1.x configuration (https://jupyterbook.org/en/stable/customize/config.html)
title: "imuvib — vibration suppression in inertial sensor signals"
author: imuvib authors
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [_build, ".*", "**/.*", "**.ipynb_checkpoints", ".venv", "data", "tests", "benchmarks", "artifacts", "report"]

execute:
  # Every build re-executes every notebook: the book's numbers must come from the code and data of this build
  # (the cache would keep outputs computed by older code or other data).
  execute_notebooks: force
  timeout: 600            # seconds per cell
  allow_errors: false
  raise_on_error: true    # a failing cell fails the build
  show_tb: true
  stderr_output: show

parse:
  myst_enable_extensions: [dollarmath, amsmath, colon_fence, deflist, substitution]

bibtex_bibfiles:
  - book/references.bib

html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
  use_download_button: true
  home_page_in_navbar: true

launch_buttons:
  thebe: false
  binderhub_url: ""
  colab_url: ""
  jupyterhub_url: ""

latex:
  latex_documents:
    targetname: imuvib.tex

sphinx:
  # The API reference (book/api.md) is generated from the docstrings (numpydoc style, read by napoleon)
  extra_extensions: [sphinx.ext.autodoc, sphinx.ext.napoleon]
  config:
    # Jupyter Book's default extensions without sphinx_thebe: Thebe is off (launch_buttons), yet the extension put
    # its `const THEBE_JS_URL` inline script on every page twice (Sphinx 7.4 adds inline scripts registered after
    # the builder starts both from the builder and from the registry), so every page threw "Identifier
    # 'THEBE_JS_URL' has already been declared", and it shipped sphinx-thebe.js/.css that no page used. This list
    # replaces Jupyter Book's and `extra_extensions` above: add any new extension here too. sphinxcontrib.bibtex is
    # listed because Jupyter Book appends it to the list this replaces; autodoc and napoleon for the API reference;
    # imuvib.book gives each notebook figure the alt text stored in its PNG.
    extensions: [sphinx_togglebutton, sphinx_copybutton, myst_nb, jupyter_book, sphinx_comments, sphinx_external_toc,
                 sphinx.ext.intersphinx, sphinx_design, sphinx_book_theme, sphinxcontrib.bibtex,
                 sphinx.ext.autodoc, sphinx.ext.napoleon, imuvib.book]
    autodoc_member_order: bysource
    autodoc_typehints: none          # the numpydoc sections state types and units
    add_module_names: false
    napoleon_google_docstring: false
    napoleon_use_rtype: false
    napoleon_use_ivar: true          # "Attributes" sections as fields (dataclass fields are documented as members)
    # Types in numpydoc sections are prose ("(N, 3) array_like", "float, optional"): not cross-references. Every
    # other reference (functions, modules, data) is still checked by -n.
    # Cross-references inside docstrings to module constants and re-exported names (":data:`FILTER_PAD`") resolve
    # to where a name is defined, not where it is re-exported, so they are not checked either; the reST of every
    # docstring still is (-W fails the build on a malformed one).
    nitpick_ignore_regex: [[py:class, ".*"], [py:obj, ".*"], [py:data, ".*"], [py:func, ".*"], [py:attr, ".*"],
                           [py:meth, ".*"], [py:exc, ".*"], [py:mod, ".*"]]
    # MathJax and the ipywidgets renderer come from the book itself (make assets), not from a CDN
    html_static_path: [_assets, book/_static]
    # book/_static/imuvib.css: glued text in the weight of the prose around it (myst-nb sets it in bold)
    html_css_files: [imuvib.css]
    mathjax_path: vendor/mathjax/tex-mml-chtml.js
    nb_ipywidgets_js:
      vendor/require.js: {}
      vendor/embed-amd.js: {"data-jupyter-widgets-cdn-only": "true"}
    bibtex_reference_style: author_year
    nb_merge_streams: true
    html_show_copyright: false
    suppress_warnings: ["mystnb.unknown_mime_type"]
