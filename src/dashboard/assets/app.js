(function () {
  function report(msg) {
    var box = document.getElementById('js-errors');
    if (!box) { box = document.createElement('pre'); box.id = 'js-errors'; box.className = 'error'; document.body.appendChild(box); }
    box.textContent += msg + '\n';
  }
  window.addEventListener('error', function (e) { report('error: ' + e.message); });
  window.addEventListener('unhandledrejection', function (e) { report('rejection: ' + e.reason); });
  document.addEventListener('DOMContentLoaded', function () {
    var sel = document.querySelectorAll('select[data-autosubmit]');
    for (var i = 0; i < sel.length; i++) {
      sel[i].addEventListener('change', function (ev) { ev.target.form.submit(); });
    }
    document.documentElement.setAttribute('data-js', 'ok');
  });
})();
