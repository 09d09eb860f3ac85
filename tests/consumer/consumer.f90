! A Fortran program built against an installed egk with pkg-config (egk-fortran.pc): tests/install_check.sh.
program consumer
  use, intrinsic :: iso_c_binding
  use egk
  implicit none
  real(c_double), target :: xyz(3, 64)
  type(c_ptr) :: context, ensemble
  type(egk_fit_options_t) :: options
  integer(c_size_t) :: count
  integer :: i
  do i = 0, 63
    xyz(:, i + 1) = [real(mod(i, 4), c_double) + 0.01_c_double * mod(i, 7), real(mod(i / 4, 4), c_double), &
                     real(i / 16, c_double) + 0.02_c_double * mod(i, 3)]
  end do
  if (egk_context_create(context) /= EGK_OK) error stop 1
  if (egk_context_set_points(context, xyz(1, 1), xyz(2, 1), xyz(3, 1), 64_c_size_t, 24_c_size_t, &
                             EGK_ARRAY_BORROW) /= EGK_OK) error stop 2
  if (egk_fit_options_default(options) /= EGK_OK) error stop 3
  if (egk_fit(context, options, ensemble) /= EGK_OK) then
    print '(a)', egk_f_last_error()
    error stop 4
  end if
  if (egk_ensemble_count(ensemble, count) /= EGK_OK) error stop 5
  print '(a, a, a, i0, a)', 'fortran consumer: egk ', egk_f_version_string(), ', ', count, ' kernels'
  call egk_ensemble_release(ensemble)
  call egk_context_release(context)
end program consumer
